"""The instrument chain of the lab framework (models.sheath.instrument_kinematics)."""

import math

import numpy as np
import pytest

from larynx_sim.models.sheath.design import LAB_DESIGN, Design
from larynx_sim.models.sheath.instrument_kinematics import InstrumentChain
from larynx_sim.models.sheath.kinematics import SheathKinematics

MM = 1e-3


def q_of(tendon=0.0, roll=0.0, advance=0.0):
    return np.array([[0, 0, 0, tendon, roll, advance]], dtype=float)


def test_lab_sheath_is_fifteen_millimetres():
    assert InstrumentChain(LAB_DESIGN).length == pytest.approx(15.0 * MM)


def test_straight_fiber_tip_is_advance_plus_length_ahead():
    chain = InstrumentChain(Design(), steerable=False)
    tip, _ = chain.frames(np.eye(4)[None], q_of(tendon=1e-3, roll=0.7, advance=-4 * MM))
    np.testing.assert_allclose(tip[0, :3, 3], [0, 0, chain.length - 4 * MM], atol=1e-15)


def test_free_sheath_matches_the_swaney_tip():
    """All notches out of the channel: the chain is SheathKinematics.tip_transform."""
    design = Design()
    chain = InstrumentChain(design)
    for tendon in (0.0, 0.4 * MM, 1.0 * MM, SheathKinematics(design.sheath).tendon_full_closure):
        tip, _ = chain.frames(np.eye(4)[None], q_of(tendon=tendon))
        np.testing.assert_allclose(tip[0], SheathKinematics(design.sheath).tip_transform(tendon), atol=1e-12)


def test_notches_inside_the_channel_stay_straight_and_the_free_ones_share_the_tendon():
    design = LAB_DESIGN
    kin = SheathKinematics(design.sheath)
    chain, lab = InstrumentChain(design), InstrumentChain(design, bend_in_channel=True)
    advance = -(chain.length - 3 * MM)  # 3 mm out: the last two notches free
    dl = 0.3 * MM
    angles = chain.notch_angles(np.array([dl]), np.array([advance]))[0]
    free = chain.notch_z + advance >= 0
    assert free.sum() == 2
    assert np.all(angles[~free] == 0.0)
    np.testing.assert_allclose(angles[free], min(dl / 2, kin.notch_capacities[0]) / kin.moment_arm)
    np.testing.assert_allclose(lab.notch_angles(np.array([dl]), np.array([advance]))[0], dl / 10 / kin.moment_arm)


def test_past_full_closure_nothing_moves():
    design = Design()
    chain = InstrumentChain(design)
    full = SheathKinematics(design.sheath).tendon_full_closure
    a, _ = chain.frames(np.eye(4)[None], q_of(tendon=full))
    b, _ = chain.frames(np.eye(4)[None], q_of(tendon=design.sheath.n_notches * design.sheath.notch_height))
    np.testing.assert_allclose(a, b, atol=1e-15)
    bend = math.degrees(math.acos(np.clip(a[0, 2, 2], -1, 1)))
    assert bend == pytest.approx(math.degrees(SheathKinematics(design.sheath).phi_max), abs=1e-6)


def test_stations_are_close_enough_and_end_at_the_tip():
    chain = InstrumentChain(LAB_DESIGN)
    tip, stations = chain.frames(np.eye(4)[None], q_of(tendon=0.9 * MM, roll=0.3, advance=6 * MM), spacing=0.3 * MM)
    frames = stations.frames()
    np.testing.assert_allclose(frames[0, -1], tip[0], atol=1e-15)
    np.testing.assert_allclose(frames[0, 0, :3, 3], 0.0, atol=1e-15)  # from the channel exit
    gaps = np.linalg.norm(np.diff(frames[0, :, :3, 3], axis=0), axis=1)
    assert gaps.max() <= 0.3 * MM + 1e-12
