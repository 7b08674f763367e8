"""Mechanical feasibility of a sheath design, from its mechanics (issue 13).

A design is feasible when, with every notch closed (the worst case the tendon can reach):
- the peak strain of the Nitinol stays within its recoverable limit
  (`SheathDesign.recoverable_strain`, default 8 %);
- the bend radius the fiber sees stays at or above the fiber's minimum;
- the full bend reaches the required 90 deg (the paper: aim at the underside of the
  vocal folds);
- and the sheath passes the endoscope's working channel (outer diameter < channel).

Peak strain: Swaney, York, Gilbert, Burgner-Kahrs and Webster, "Design, fabrication,
and testing of a needle-sized wrist for surgical instruments", Journal of Medical
Devices (ASME) 11(1), 014501, 2017 (the paper's source of the kinematics; the same form
is in York et al., "A wrist for needle-sized surgical robots", ICRA 2015). With kappa the
tube-axis curvature of a notch and y the signed distance of a material line from the
neutral axis (positive toward the spine, away from the cut), the line's length is
h (1 + y kappa / (1 + ybar kappa)), so its strain is

    eps = kappa y / (1 + ybar kappa).

The spine's outer surface, y = ro - ybar, is stretched; its cut edge, y = -(ro - w + ybar),
is compressed. At closure kappa = 1/ro, so eps = (ro - ybar) / (ro + ybar) on the outer
surface, whatever h and n: for a given tube only a deeper cut (ybar toward ro) lowers it. For deep cuts the
outer surface governs (the paper's design); for cuts shallower than about 0.9 mm of this
tube the cut edge does, so both are checked. A pre-curved sheath is stress-free at rest,
so strain counts from the rest shape: (1 + eps_closed) / (1 + eps_rest) - 1.

Tendon force: the notch springs (E I / h each, models.sheath.sheath_spec) held at closure, their
moment over the tendon's arm ri + ybar, quasi-static and without friction.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

from larynx_sim.models.errors import ParameterError
from larynx_sim.models.sheath.design import Design
from larynx_sim.models.sheath.kinematics import SheathKinematics
from larynx_sim.models.sheath.sheath_spec import joint_stiffness
from larynx_sim.models.units import m_to_mm, rad_to_deg

REQUIRED_BEND = math.radians(90.0)  # [rad] the paper's requirement
CHANNEL_DIAMETER = 2.0e-3  # [m] working channel of the Pentax VNL-1570STK (facts.md)


@dataclass(frozen=True)
class Feasibility:
    """The mechanics of one design at full closure and the rules it breaks (SI inside).

    peak_strain: peak strain of the Nitinol at full closure [-] (Swaney et al. 2017);
    strain_limit: the recoverable limit used [-]; min_bend_radius: smallest bend radius
    the fiber sees [m]; fiber_min_bend_radius [m]; full_bend: phi_max [rad];
    tendon_travel: tendon displacement to full closure [m]; tendon_force: tendon tension
    at full closure [N]; passes_channel: outer diameter < channel diameter;
    reasons: one line per violated rule, empty when feasible.
    """

    peak_strain: float
    strain_limit: float
    min_bend_radius: float
    fiber_min_bend_radius: float
    full_bend: float
    tendon_travel: float
    tendon_force: float
    passes_channel: bool
    reasons: tuple[str, ...]

    @property
    def feasible(self) -> bool:
        """True when no rule is violated."""
        return not self.reasons

    def as_record(self) -> dict:
        """The numbers in edge units (%, mm, deg, N) for tables and JSON."""
        return {
            "peak_strain_pct": 100.0 * self.peak_strain,
            "strain_limit_pct": 100.0 * self.strain_limit,
            "min_bend_radius_mm": m_to_mm(self.min_bend_radius),
            "fiber_min_bend_radius_mm": m_to_mm(self.fiber_min_bend_radius),
            "full_bend_deg": rad_to_deg(self.full_bend),
            "tendon_travel_mm": m_to_mm(self.tendon_travel),
            "tendon_force_n": self.tendon_force,
            "passes_channel": self.passes_channel,
            "feasible": self.feasible,
            "reasons": list(self.reasons),
        }


def swaney_strain(kappa: float, y: float, ybar: float) -> float:
    """Strain [-] of a material line at signed distance `y` [m] from the neutral axis of a
    notch whose tube axis has curvature `kappa` [1/m], neutral axis at `ybar` [m]."""
    return kappa * y / (1.0 + ybar * kappa)


def fiber_distances(kin: SheathKinematics) -> tuple[float, float]:
    """Signed distances [m] from the neutral axis of the spine's outer surface (> 0,
    stretched by the bend) and of its cut edge (< 0, compressed)."""
    s = kin.design
    return s.outer_radius - kin.neutral_axis, -(s.outer_radius - s.notch_width + kin.neutral_axis)


def peak_strain(kin: SheathKinematics) -> float:
    """Largest strain magnitude [-] in a notch at full closure, counted from the rest shape."""
    ybar = kin.neutral_axis
    kappa_closed = float(kin.notch_arcs(kin.tendon_full_closure)[0][0])
    kappa_rest = float(kin.notch_arcs(0.0)[0][0])
    strains = []
    for y in fiber_distances(kin):
        closed, rest = swaney_strain(kappa_closed, y, ybar), swaney_strain(kappa_rest, y, ybar)
        strains.append(abs((1.0 + closed) / (1.0 + rest) - 1.0))
    return max(strains)


def closure_tendon_force(design: Design, kin: SheathKinematics) -> float:
    """Tendon tension [N] holding every notch closed: spring moment E I / h x deflection
    from rest, over the moment arm ri + ybar."""
    deflection = kin.notch_closure_angle - kin.rest_notch_angle
    return joint_stiffness(design) * deflection / kin.moment_arm


def strain_reason(strain: float, limit: float) -> str | None:
    """The line for a peak strain [-] above the recoverable `limit` [-], else None."""
    if strain <= limit:
        return None
    return (f"the peak strain of the Nitinol at full closure is {100.0 * strain:.2f} %: above the recoverable "
            f"limit of {100.0 * limit:.2f} % (recoverable_strain_pct), the notches would not spring back")


def bend_radius_reason(radius: float, fiber_minimum: float) -> str | None:
    """The line for a bend radius [m] under the fiber's minimum [m], else None."""
    if radius >= fiber_minimum:
        return None
    return (f"the sheath's minimum bend radius is {m_to_mm(radius):.2f} mm: under the fiber's minimum of "
            f"{m_to_mm(fiber_minimum):.2f} mm (min_bend_radius_mm), the fiber would break at full closure")


def full_bend_reason(bend: float, required: float) -> str | None:
    """The line for a full bend [rad] under the `required` one [rad], else None."""
    if bend >= required:
        return None
    return (f"the sheath's full bend is {rad_to_deg(bend):.1f} deg: under the {rad_to_deg(required):.0f} deg "
            f"required (the paper's 90 deg: to aim at the underside of the vocal folds)")


def channel_reason(outer_diameter: float, channel_diameter: float, what: str = "the sheath's outer diameter",
                   key: str = "outer_diameter_mm") -> str | None:
    """The line for an instrument of `outer_diameter` [m] (`what`, set by design `key`)
    that does not pass the channel [m], else None."""
    if outer_diameter < channel_diameter:
        return None
    return (f"{what} is {m_to_mm(outer_diameter):.2f} mm: it does not pass the "
            f"{m_to_mm(channel_diameter):.2f} mm working channel ({key} must be smaller)")


def check_fits_channel(design: Design, source: str, channel_diameter: float = CHANNEL_DIAMETER) -> None:
    """ParameterError (one line naming `source`) unless both instruments of `design`, the
    sheath and the traditional bare fiber, pass the working channel: a design that cannot
    enter the scope cannot be built, so it is refused where it is read (models.sheath
    .design_file) and where a scene is described (sim.scene.builder), not only ranked
    infeasible as a study's design point is."""
    reasons = (channel_reason(design.sheath.outer_diameter, channel_diameter),
               channel_reason(design.traditional.diameter, channel_diameter, "the traditional fiber's diameter",
                              "[traditional_fiber] diameter_mm"))
    for reason in reasons:
        if reason is not None:
            raise ParameterError(f"{source}: {reason}")


def _check_positive(name: str, value: float, shown: str) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0.0:
        raise ParameterError(f"{name} = {shown} is not allowed: must be a finite number > 0")


def assess(design: Design, channel_diameter: float = CHANNEL_DIAMETER,
           required_bend: float = REQUIRED_BEND) -> Feasibility:
    """Feasibility of `design` through a working channel of `channel_diameter` [m], for a
    full bend of at least `required_bend` [rad]."""
    _check_positive("channel diameter", channel_diameter, f"{channel_diameter!r} m")
    _check_positive("required bend", required_bend, f"{required_bend!r} rad")
    s = design.sheath
    kin = SheathKinematics(s)
    strain, radius, bend = peak_strain(kin), kin.min_bend_radius, kin.phi_max
    fiber = design.fiber.min_bend_radius
    reasons = (strain_reason(strain, s.recoverable_strain), bend_radius_reason(radius, fiber),
               full_bend_reason(bend, required_bend), channel_reason(s.outer_diameter, channel_diameter))
    return Feasibility(
        peak_strain=strain, strain_limit=s.recoverable_strain, min_bend_radius=radius,
        fiber_min_bend_radius=fiber, full_bend=bend, tendon_travel=kin.tendon_full_closure,
        tendon_force=closure_tendon_force(design, kin), passes_channel=s.outer_diameter < channel_diameter,
        reasons=tuple(r for r in reasons if r is not None),
    )
