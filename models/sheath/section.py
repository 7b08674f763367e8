"""Cross-section of one asymmetric notch: the uncut annular segment that forms the spine.

Coordinates: x across the tube, pointing to the cut side (the side the notch opens
on); the tube axis is z. The cut removes every point with x > ro - w, where w is the
cut depth [m] measured from the outer surface. What stays is the annulus
ri <= r <= ro intersected with x <= ro - w (Swaney et al. 2017, asymmetric notch).

All lengths in metres, areas in m^2, second moments in m^4.
"""

from dataclasses import dataclass
import math


@dataclass(frozen=True)
class SegmentProperties:
    """Area [m^2], centroid distance from the circle centre [m] and second moment
    about the centre line parallel to the chord [m^4] of a circular segment."""

    area: float
    centroid: float
    second_moment: float


def circular_segment(radius: float, chord_distance: float) -> SegmentProperties:
    """Properties of the part of a disc of `radius` [m] beyond a chord at signed
    distance `chord_distance` [m] from the centre.

    Standard circular-segment formulas with half-angle a = acos(d / r):
    A = r^2 (a - sin a cos a), centroid 2 r sin^3 a / (3 (a - sin a cos a)),
    I = r^4 / 4 (a + sin a cos a - 2 sin a cos^3 a) about the parallel diameter.
    """
    if chord_distance >= radius:
        return SegmentProperties(0.0, 0.0, 0.0)
    if chord_distance <= -radius:
        return SegmentProperties(math.pi * radius**2, 0.0, math.pi * radius**4 / 4.0)
    a = math.acos(chord_distance / radius)
    s, c = math.sin(a), math.cos(a)
    area = radius**2 * (a - s * c)
    centroid = 2.0 * radius * s**3 / (3.0 * (a - s * c))
    second_moment = radius**4 / 4.0 * (a + s * c - 2.0 * s * c**3)
    return SegmentProperties(area, centroid, second_moment)


@dataclass(frozen=True)
class NotchSection:
    """The spine left by one notch.

    neutral_axis: distance ybar [m] from the tube axis to the centroid of the spine,
        on the side opposite the cut (positive).
    area: spine area [m^2].
    second_moment: second moment of area about the neutral axis, bending in the x-z
        plane [m^4].
    """

    neutral_axis: float
    area: float
    second_moment: float


def notch_section(outer_radius: float, inner_radius: float, cut_depth: float) -> NotchSection:
    """Spine of a notch cut `cut_depth` [m] deep into a tube of radii ro > ri [m]."""
    # The spine is the part of the annulus with x <= ro - w, i.e. the segment beyond the
    # chord at distance d = w - ro on the far side, outer disc minus inner disc.
    d = cut_depth - outer_radius
    outer = circular_segment(outer_radius, d)
    inner = circular_segment(inner_radius, d)
    area = outer.area - inner.area
    if area <= 0.0:
        raise ValueError(f"notch leaves no material (area {area:g} m^2)")
    ybar = (outer.area * outer.centroid - inner.area * inner.centroid) / area
    second_moment = outer.second_moment - inner.second_moment - area * ybar**2
    return NotchSection(neutral_axis=ybar, area=area, second_moment=second_moment)
