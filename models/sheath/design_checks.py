"""Warnings about designs that parse but would not work as a sheath.

A design file may give any positive numbers; these are the ones a designer should hear
about when the file is read:
- a full bend past 180 deg: the steered tip turns back on itself;
- a full bend under 90 deg: the paper's requirement (reach the underside of the vocal
  folds) cannot be met;
- a minimum bend radius under the fiber's own minimum: the fiber would break.
The last two are rules of models.sheath.feasibility, which decides; their lines here are its
own (`assess`: same numbers, same words), so the warning and the verdict cannot differ.
Its other rules, the peak strain and the working channel, are decided there only.
"""

from __future__ import annotations

import math
import warnings

from larynx_sim.models.sheath.design import Design
from larynx_sim.models.sheath.feasibility import REQUIRED_BEND, assess, bend_radius_reason, full_bend_reason

REQUIRED_BEND_DEG = math.degrees(REQUIRED_BEND)
MOST_BEND_DEG = 180.0


class DesignWarning(UserWarning):
    """A design that is allowed but implausible; the CLI prints it as one line."""


def design_warnings(design: Design) -> list[str]:
    """One line per implausible property of the sheath (empty for the paper's design)."""
    verdict = assess(design)
    bend_deg = math.degrees(verdict.full_bend)
    out = []
    if bend_deg > MOST_BEND_DEG:
        out.append(f"the sheath's full bend is {bend_deg:.0f} deg: past {MOST_BEND_DEG:.0f} deg the tip turns back "
                   f"on itself (n_notches x notch_height_mm too large for the tube)")
    shared = (full_bend_reason(verdict.full_bend, REQUIRED_BEND),
              bend_radius_reason(verdict.min_bend_radius, verdict.fiber_min_bend_radius))
    out += [line for line in shared if line is not None]
    return out


def warn_about(design: Design, source: str) -> None:
    """Issue each of `design_warnings` as a DesignWarning naming `source`."""
    for message in design_warnings(design):
        warnings.warn(f"{source}: {message}", DesignWarning, stacklevel=2)
