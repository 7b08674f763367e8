"""Reading a design file: the TOML parsed over a base design (models.sheath.design), then
checked against the sheath's mechanics (models.sheath.design_checks warns of an
implausible design).

Apart from models.sheath.design because the checks need the kinematics and the
feasibility rules, which need the design's dataclasses.
"""

from __future__ import annotations

from pathlib import Path

from larynx_sim.models.files.input_files import read_text
from larynx_sim.models.sheath.design import Design, design_from_toml
from larynx_sim.models.sheath.design_checks import warn_about
from larynx_sim.models.sheath.feasibility import check_fits_channel


def load_design(path: str | Path | None, base: Design | None = None) -> Design:
    """Read a design TOML file (mm, deg) over `base` (default: the paper's design);
    None gives `base`. A design whose sheath or traditional fiber does not pass the
    working channel is refused (models.sheath.feasibility.check_fits_channel); an
    implausible one (models.sheath.design_checks) is read with a DesignWarning."""
    base = Design() if base is None else base
    if path is None:
        return base
    design = design_from_toml(read_text(path, "design file"), source=str(path), base=base)
    check_fits_channel(design, str(path))
    warn_about(design, str(path))
    return design
