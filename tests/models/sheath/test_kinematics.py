import math

import numpy as np
import pytest

from larynx_sim.models.errors import ParameterError
from larynx_sim.models.sheath.design import SheathDesign
from larynx_sim.models.sheath.kinematics import SheathKinematics, share_tendon

PAPER = SheathKinematics(SheathDesign())


def test_paper_figures():
    assert math.degrees(PAPER.phi_max) == pytest.approx(107.15, abs=0.06)
    assert PAPER.min_bend_radius * 1e3 == pytest.approx(6.9, abs=0.1)
    assert PAPER.neutral_axis * 1e3 == pytest.approx(0.466, abs=0.0005)
    assert PAPER.tendon_full_closure * 1e3 == pytest.approx(1.71, abs=0.005)
    assert PAPER.steering_length * 1e3 == pytest.approx(15.0)


def test_bend_is_linear_in_tendon_displacement():
    for dl in np.linspace(0, PAPER.tendon_full_closure, 7):
        assert PAPER.bending_angle(dl) == pytest.approx(dl / PAPER.moment_arm, rel=1e-12, abs=1e-15)
    assert PAPER.bending_angle(PAPER.tendon_full_closure) == pytest.approx(PAPER.phi_max)


def test_closed_notch_has_cut_faces_touching():
    """At closure the outer wall on the cut side, at x = +ro, has zero length."""
    kappa, s = PAPER.notch_arcs(PAPER.tendon_full_closure)
    ro = PAPER.design.outer_radius
    np.testing.assert_allclose(s * (1 - kappa * ro), 0.0, atol=1e-15)
    np.testing.assert_allclose(kappa, 1 / ro)


def _planar_tip(design, dl):
    """Tip (x, z) and heading by walking the chain in the bending plane, from geometry
    alone: each notch turns by theta = dl_i / (ri + ybar) while its spine, on the neutral
    axis, keeps its length h, so the tube axis runs an arc of length h - ybar theta."""
    ybar = SheathKinematics(design).neutral_axis
    theta = dl / design.n_notches / (design.inner_radius + ybar)
    x = z = heading = 0.0
    for _ in range(design.n_notches):
        radius = (design.notch_height - ybar * theta) / theta
        x += radius * (math.cos(heading) - math.cos(heading + theta))
        z += radius * (math.sin(heading + theta) - math.sin(heading))
        heading += theta
        x += design.notch_spacing * math.sin(heading)
        z += design.notch_spacing * math.cos(heading)
    x += design.end_cap_length * math.sin(heading)
    z += design.end_cap_length * math.cos(heading)
    return x, z, heading


@pytest.mark.parametrize("design", [SheathDesign(), SheathDesign(n_notches=6, notch_height=0.25e-3,
                                                                 notch_spacing=1.0e-3)])
@pytest.mark.parametrize("fraction", [0.1, 0.5, 1.0])
def test_tip_matches_planar_walk(design, fraction):
    kin = SheathKinematics(design)
    dl = fraction * kin.tendon_full_closure
    x, z, heading = _planar_tip(design, dl)
    tip = kin.tip_transform(dl)
    np.testing.assert_allclose(tip[[0, 2], 3], [x, z], atol=1e-12)
    assert math.atan2(tip[0, 2], tip[2, 2]) == pytest.approx(heading)
    assert tip[1, 3] == pytest.approx(0.0, abs=1e-15)


def test_straight_tip_at_rest():
    tip = PAPER.tip_transform(0.0)
    np.testing.assert_allclose(tip[:3, :3], np.eye(3))
    assert tip[2, 3] == pytest.approx(10 * (0.19e-3 + 1.31e-3) + 1.0e-3)


def test_share_tendon_passes_excess_of_closed_notches_on():
    shares = share_tendon(4.5, np.array([1.0, 2.0, 3.0]))
    np.testing.assert_allclose(shares, [1.0, 1.75, 1.75])
    np.testing.assert_allclose(share_tendon(5.5, np.array([1.0, 2.0, 3.0])), [1.0, 2.0, 2.5])
    np.testing.assert_allclose(share_tendon(6.0, np.array([1.0, 2.0, 3.0])), [1.0, 2.0, 3.0])
    np.testing.assert_allclose(share_tendon(0.9, np.array([1.0, 2.0, 3.0])), [0.3, 0.3, 0.3])


def test_equal_notches_share_equally_and_close_together():
    angles = PAPER.notch_angles(0.7 * PAPER.tendon_full_closure)
    np.testing.assert_allclose(angles, angles[0])
    np.testing.assert_allclose(PAPER.notch_angles(PAPER.tendon_full_closure), PAPER.notch_closure_angle)


def test_precurvature_uses_up_tendon_travel():
    design = SheathDesign(precurvature=math.radians(10))
    kin = SheathKinematics(design)
    assert math.degrees(kin.bending_angle(0.0)) == pytest.approx(10.0)
    assert kin.bending_angle(kin.tendon_full_closure) == pytest.approx(PAPER.phi_max)
    assert PAPER.tendon_full_closure - kin.tendon_full_closure == pytest.approx(math.radians(10) * kin.moment_arm)


@pytest.mark.parametrize("dl, match", [
    (1.8e-3, r"1.8 mm is not allowed: must be in \[0, 1.712974\] mm"),
    (-1e-4, r"-0.1 mm is not allowed"),
    (float("nan"), r"not a finite number"),
])
def test_displacement_outside_the_mechanism_is_refused(dl, match):
    with pytest.raises(ParameterError, match=match):
        PAPER.tip_transform(dl)
