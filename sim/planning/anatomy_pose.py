"""Writing a placed endoscope pose into an anatomy.toml, the old pose kept as comments,
and the airway axis an anatomy's placement works from.

The text is edited, not regenerated, so the file's own comments stay: the top-level
`entry_point`, `tip_base` and `initial_configuration` (multi-line arrays included) are
commented out where they stand, the new ones go in their place (before the first table
where there were none), and the `[placement]` table (what `place` did) replaces any
earlier one at the end.
"""

from __future__ import annotations

from pathlib import Path
import tomllib

import numpy as np

from larynx_sim.models.anatomy.airway_axis import AirwayAxis, airway_axis
from larynx_sim.models.anatomy.loader import TOML_NAME
from larynx_sim.models.anatomy.surfaces import Anatomy
from larynx_sim.models.ct.anatomy_folder import toml_table, toml_value
from larynx_sim.models.errors import InputFileError

POSE_KEYS = ("entry_point", "tip_base", "initial_configuration")


def _is_table(line: str) -> bool:
    return line.lstrip().startswith("[")


def _key(line: str) -> str | None:
    if line.lstrip().startswith("#") or "=" not in line:
        return None
    return line.split("=", 1)[0].strip()


def _pose_lines(entry_mm, toward_mm, q) -> list[str]:
    return [f"entry_point = {toml_value([round(float(x), 3) for x in entry_mm])}",
            f"tip_base = {toml_value([round(float(x), 3) for x in toward_mm])}",
            f"initial_configuration = {toml_value([round(float(x), 6) for x in q])}"]


def rewrite_pose(text: str, entry_mm, toward_mm, q, placement: dict, note: str) -> str:
    """anatomy.toml `text` with the new pose (mm, q in SI) and `[placement]` (module doc);
    `note` heads the commented-out old pose."""
    lines = text.rstrip("\n").split("\n")
    first_table = next((i for i, line in enumerate(lines) if _is_table(line)), len(lines))
    top, rest = lines[:first_table], lines[first_table:]
    out, last, depth, noted = [], None, 0, False
    for line in top:
        if depth > 0 or _key(line) in POSE_KEYS:
            if not noted:
                out.append(f"# {note}")
                noted = True
            depth = max(0, depth + line.count("[") - line.count("]"))
            out.append(f"# {line}")
            last = len(out)
        else:
            out.append(line)
    pose = _pose_lines(entry_mm, toward_mm, q)
    out = out[:last] + pose + out[last:] if last is not None else out + ([""] if out and out[-1] else []) + pose
    kept, skipping = [], False
    for line in rest:
        if _is_table(line):
            skipping = line.strip() == "[placement]"
        if not skipping:
            kept.append(line)
    body = "\n".join(out + ([""] if kept else []) + kept).rstrip("\n")
    new = body + "\n\n" + toml_table("placement", placement)
    tomllib.loads(new)  # a bug here must not leave a file the loader refuses
    return new


def read_airway_axis(folder: Path | None) -> AirwayAxis | None:
    """The `[airway]` table of `folder`'s anatomy.toml (written by import-ct), or None."""
    if folder is None or not (folder / TOML_NAME).is_file():
        return None
    where = f"anatomy file '{folder / TOML_NAME}'"
    try:
        table = tomllib.loads((folder / TOML_NAME).read_text(encoding="utf-8")).get("airway")
    except (tomllib.TOMLDecodeError, UnicodeDecodeError, OSError) as exc:
        raise InputFileError(f"{where} cannot be read: {' '.join(str(exc).split())}") from None
    return None if table is None else AirwayAxis.from_toml_table(table, where)


def anatomy_axis(anatomy: Anatomy, folder: Path | None, superior=None) -> tuple[AirwayAxis, str]:
    """The anatomy's airway axis and where it came from: `[airway]` of its anatomy.toml,
    else computed from the scored surface with `superior` (or, without it, against the
    existing entry axis: the scope points down the airway)."""
    if superior is None:
        stored = read_airway_axis(folder)
        if stored is not None:
            return stored, "anatomy.toml [airway] (from the CT)"
        up, how = -np.asarray(anatomy.entry_direction, dtype=float), "superior = against the existing entry axis"
    else:
        up, how = np.asarray(superior, dtype=float), "superior = --superior-axis"
    return airway_axis(anatomy.scored, up), f"computed from the scored surface ({how})"
