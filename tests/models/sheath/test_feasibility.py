"""Feasibility from mechanics (models.sheath.feasibility), checked against hand computations.

The paper's tube: ro = 0.55 mm, ri = 0.45 mm, cut w = 0.94 mm, h = 0.19 mm, u = 1.31 mm,
n = 10, E = 40 GPa. Its spine (the annulus left of the chord x = ro - w) is integrated
here on its own, in polar coordinates, not with models.sheath.section's segment formulas.
"""

import math

import numpy as np
import pytest

from larynx_sim.models.errors import ParameterError
from larynx_sim.models.sheath.design import LAB_DESIGN, Design
from larynx_sim.models.sheath.feasibility import CHANNEL_DIAMETER, assess, swaney_strain
from larynx_sim.sim.physics.sheath_sim import SheathSimulator

RO, RI, W, H, U, N, E = 0.55e-3, 0.45e-3, 0.94e-3, 0.19e-3, 1.31e-3, 10, 40e9
LOOSE = 0.10  # a strain limit the paper's tube meets, to test the other rules one at a time


def spine_by_integration(ro=RO, ri=RI, w=W):
    """ybar [m] and I about the neutral axis [m^4] of the spine: at radius r it spans the
    angles |phi| <= a(r) = acos((w - ro) / r) around the side opposite the cut, where
    x = -r cos(phi); integrate over phi by hand, over r with the trapezoid rule."""
    r = np.linspace(ri, ro, 200_001)
    a = np.arccos(np.clip((w - ro) / r, -1.0, 1.0))
    area = np.trapezoid(2.0 * a * r, r)
    ybar = np.trapezoid(2.0 * np.sin(a) * r**2, r) / area
    second_moment_centre = np.trapezoid((a + np.sin(a) * np.cos(a)) * r**3, r)
    return ybar, second_moment_centre - area * ybar**2


def test_the_spine_integrates_to_the_sections_values():
    ybar, second_moment = spine_by_integration()
    assert ybar == pytest.approx(0.46590e-3, rel=1e-4)  # facts.md: about 0.466 mm
    assert second_moment == pytest.approx(Design().sheath.section.second_moment, rel=1e-5)
    assert second_moment == pytest.approx(1.0812e-16, rel=1e-4)


def test_the_papers_numbers_match_the_hand_computation():
    ybar, second_moment = spine_by_integration()  # 0.46590 mm, 1.0812e-16 m^4
    f = assess(Design())
    # At closure the cut's outer edge (x = +ro) has zero length: kappa = 1/ro, so the
    # outer surface of the spine is stretched by (ro - ybar) / (ro + ybar)
    # = 0.08410 / 1.01590 = 0.08278; the cut edge is compressed by
    # (ro - w + ybar) / (ro + ybar) = 0.07590 / 1.01590 = 0.0747, less.
    assert f.peak_strain == pytest.approx((RO - ybar) / (RO + ybar), rel=1e-6)
    assert f.peak_strain == pytest.approx(0.08278, abs=1e-5)
    # phi_max = n h / (ro + ybar) = 1.9 / 1.01590 = 1.87026 rad = 107.158 deg
    assert math.degrees(f.full_bend) == pytest.approx(107.158, abs=1e-3)
    # travel = phi_max (ri + ybar) = 1.87026 x 0.91590 mm = 1.71297 mm
    assert f.tendon_travel == pytest.approx(1.71297e-3, rel=1e-5)
    # force = (E I / h) theta_max / (ri + ybar)
    #       = (40e9 x 1.0812e-16 / 0.19e-3) x 0.187026 / 0.91590e-3 = 0.022763 x 204.20 = 4.648 N
    assert f.tendon_force == pytest.approx(E * second_moment / H * (H / (RO + ybar)) / (RI + ybar), rel=1e-6)
    assert f.tendon_force == pytest.approx(4.648, abs=1e-3)
    # radius = (n h ro / (ro + ybar) + (n - 1) u) / phi_max = (1.02865 + 11.79) / 1.87026 = 6.854 mm
    assert f.min_bend_radius == pytest.approx((N * H * RO / (RO + ybar) + (N - 1) * U) / (N * H / (RO + ybar)))
    assert f.min_bend_radius == pytest.approx(6.854e-3, abs=1e-6)
    assert f.fiber_min_bend_radius == 6.0e-3 and f.strain_limit == 0.08 and f.passes_channel


def test_swaneys_form_at_the_kinematics_closure_curvature():
    """eps = kappa y / (1 + ybar kappa) with kappa = 1/ro and y = ro - ybar."""
    ybar, _ = spine_by_integration()
    assert swaney_strain(1.0 / RO, RO - ybar, ybar) == pytest.approx(0.08278, abs=1e-5)
    assert swaney_strain(0.0, RO - ybar, ybar) == 0.0


def test_the_papers_design_breaks_the_8_pct_limit_by_strain_alone():
    """8.28 % at full closure: above the usual 8 % of superelastic Nitinol, below 8.5 %."""
    f = assess(Design())
    assert not f.feasible
    (reason,) = f.reasons
    assert "8.28 %" in reason and "8.00 %" in reason and "recoverable_strain_pct" in reason
    assert assess(Design().with_sheath(recoverable_strain=0.085)).feasible
    # The lab's model of the prototype cuts 0.935 mm: ybar 0.46406 mm, (0.08594 / 1.01406) = 8.47 %
    assert assess(LAB_DESIGN).peak_strain == pytest.approx(0.08475, abs=1e-5)


def test_a_deeper_cut_lowers_the_strain_whatever_the_notch_height():
    ybar, _ = spine_by_integration(w=1.0e-3)  # 0.49033 mm: (0.05967 / 1.04033) = 5.74 %
    deep = assess(Design().with_sheath(notch_width=1.0e-3))
    assert deep.peak_strain == pytest.approx((RO - ybar) / (RO + ybar), rel=1e-6)
    assert deep.peak_strain == pytest.approx(0.05736, abs=1e-5) and deep.feasible
    taller = assess(Design().with_sheath(notch_height=0.22e-3))  # closure strain does not depend on h
    assert taller.peak_strain == pytest.approx(assess(Design()).peak_strain, rel=1e-12)


def test_a_shallow_cut_is_limited_by_its_compressed_cut_edge():
    ybar, _ = spine_by_integration(w=0.85e-3)  # 0.43330 mm
    f = assess(Design().with_sheath(notch_width=0.85e-3))
    cut_edge = (RO - 0.85e-3 + ybar) / (RO + ybar)  # 0.13330 / 0.98330 = 13.56 %
    assert (RO - ybar) / (RO + ybar) < cut_edge  # the stretched outer surface: 11.87 %
    assert f.peak_strain == pytest.approx(cut_edge, rel=1e-6)
    assert any("13.56 %" in r for r in f.reasons)


def test_pre_curvature_counts_strain_and_force_from_the_rest_shape():
    """10 deg at rest (the prototype): 1 deg per notch is stress-free. A line at y from the
    neutral axis is h + y theta long, so eps = y (theta_max - theta0) / (h + y theta0)
    = 0.08410 x 0.169573 / (0.19 + 0.0014678) = 7.45 %, and the force drops by
    theta0 / theta_max: 4.648 x (1 - 0.017453 / 0.187026) = 4.214 N."""
    ybar, _ = spine_by_integration()
    theta_max, theta0, y = H / (RO + ybar), math.radians(1.0), RO - ybar
    f = assess(Design().with_sheath(precurvature=math.radians(10.0)))
    assert f.peak_strain == pytest.approx(y * (theta_max - theta0) / (H + y * theta0), rel=1e-9)
    assert f.peak_strain == pytest.approx(0.07448, abs=1e-5) and f.feasible
    assert f.tendon_force == pytest.approx(4.214, abs=1e-3)
    assert f.tendon_travel == pytest.approx(1.71297e-3 * (1 - theta0 / theta_max), rel=1e-5)


def test_too_few_notches_break_the_90_deg_rule():
    # 5 x 0.19 / 1.01590 = 0.93513 rad = 53.6 deg
    f = assess(Design().with_sheath(n_notches=5, recoverable_strain=LOOSE))
    (reason,) = f.reasons
    assert "53.6 deg" in reason and "under the 90 deg" in reason
    assert math.degrees(f.full_bend) == pytest.approx(53.58, abs=0.01)
    asked = assess(Design().with_sheath(recoverable_strain=LOOSE), required_bend=math.radians(120.0))
    assert asked.reasons == ("the sheath's full bend is 107.2 deg: under the 120 deg required (the paper's 90 deg: "
                             "to aim at the underside of the vocal folds)",)


def test_taller_notches_break_the_fibers_bend_radius():
    # h = 0.25 mm: (10 x 0.25 x 0.55 / 1.01590 + 9 x 1.31) / (2.5 / 1.01590) = 13.1435 / 2.46087 = 5.34 mm
    f = assess(Design().with_sheath(notch_height=0.25e-3, recoverable_strain=LOOSE))
    (reason,) = f.reasons
    assert "5.34 mm" in reason and "6.00 mm" in reason
    assert f.min_bend_radius == pytest.approx(5.341e-3, abs=1e-6)


def test_a_sheath_as_wide_as_the_channel_does_not_pass():
    wide = assess(Design().with_sheath(outer_diameter=2.1e-3))
    assert not wide.passes_channel
    assert any("outer diameter is 2.10 mm" in r and "2.00 mm working channel" in r for r in wide.reasons)
    loose = Design().with_sheath(recoverable_strain=LOOSE)
    assert assess(loose, channel_diameter=1.1e-3).reasons == (
        "the sheath's outer diameter is 1.10 mm: it does not pass the 1.10 mm working channel "
        "(outer_diameter_mm must be smaller)",)
    assert assess(loose, channel_diameter=1.2e-3).feasible and CHANNEL_DIAMETER == 2.0e-3


def test_the_record_is_in_edge_units():
    record = assess(Design()).as_record()
    assert record["peak_strain_pct"] == pytest.approx(8.278, abs=1e-3)
    assert record["strain_limit_pct"] == pytest.approx(8.0)
    assert record["min_bend_radius_mm"] == pytest.approx(6.854, abs=1e-3)
    assert record["fiber_min_bend_radius_mm"] == pytest.approx(6.0)
    assert record["full_bend_deg"] == pytest.approx(107.158, abs=1e-3)
    assert record["tendon_travel_mm"] == pytest.approx(1.7130, abs=1e-4)
    assert record["tendon_force_n"] == pytest.approx(4.648, abs=1e-3)
    assert record["passes_channel"] is True and record["feasible"] is False
    assert isinstance(record["reasons"], list) and len(record["reasons"]) == 1


def test_the_closure_force_matches_the_mujoco_settle():
    """At 0.999 of closure the notches sit just short of their stops, so the tendon holds
    the springs alone: MuJoCo gives 4.60 N, the analytic 0.999 x 4.648 = 4.643 N."""
    design = Design()
    f = assess(design)
    settled = SheathSimulator(design).settle(0.999 * f.tendon_travel)
    assert settled.tendon_tension == pytest.approx(0.999 * f.tendon_force, rel=0.02)


@pytest.mark.parametrize("kwargs, words", [
    ({"channel_diameter": float("nan")}, "channel diameter = nan m"),
    ({"channel_diameter": 0.0}, "channel diameter = 0.0 m"),
    ({"required_bend": -1.0}, "required bend = -1.0 rad"),
])
def test_bad_arguments_are_refused_with_one_line(kwargs, words):
    with pytest.raises(ParameterError) as err:
        assess(Design(), **kwargs)
    assert words in str(err.value) and "> 0" in str(err.value) and "\n" not in str(err.value)
