"""Loading an :class:`Anatomy` from a built-in phantom, a scan folder or a bare mesh.

A spec is one of:
- a built-in phantom name (``models.anatomy.phantom.PHANTOM_NAMES``);
- a folder with ``anatomy.toml`` and ``tissue.stl`` (and optionally
  ``tissue_cropped.stl``, the scored surface), or ``anatomy.toml`` with only
  ``tissue_cropped.stl`` (it is then the collision surface too), or that
  ``anatomy.toml`` itself;
- a bare mesh file (.stl, .obj, .ply), with the entry pose from ``--entry-mm`` and
  ``--toward-mm`` [mm].
Lengths in files are in the file's units (mm or m); the Anatomy is SI [m].
"""

from __future__ import annotations

import math
from pathlib import Path
import tomllib
from typing import Any, Sequence

import numpy as np

from larynx_sim.models.anatomy.mesh_io import MESH_SUFFIXES, UNIT_SCALE, check_units, load_mesh
from larynx_sim.models.anatomy.surfaces import Anatomy, TriangleMesh
from larynx_sim.models.errors import InputFileError, ParameterError
from larynx_sim.models.files.input_files import read_text

TOML_NAME = "anatomy.toml"
TISSUE_NAME = "tissue.stl"
SCORED_NAME = "tissue_cropped.stl"
TOML_KEYS = ("units", "entry_point", "tip_base", "initial_configuration", "fiducials",
             "source", "airway", "placement")  # the last three: tables of `import-ct` and `place`
ENTRY_MARGIN = 5.0e-3  # how far outside the tissue's bounding box the entry may lie [m]
_POSE_HINT = "pass --entry-mm X,Y,Z --toward-mm X,Y,Z"


def _phantom_names() -> tuple[str, ...]:
    try:
        from larynx_sim.models.anatomy.phantom import PHANTOM_NAMES
    except ModuleNotFoundError as exc:
        if exc.name != "larynx_sim.models.anatomy.phantom":
            raise
        return ()
    return tuple(PHANTOM_NAMES)


def parse_triplet_mm(text: str, flag: str = "--entry-mm") -> tuple[float, float, float]:
    """ "X,Y,Z" [mm] -> (x, y, z) [mm]; ParameterError naming `flag` otherwise."""
    parts = str(text).split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise ParameterError(f"{flag} {text!r} is not allowed: must be three finite numbers X,Y,Z [mm]")
    return values


def _flag_triplet(value: Any, flag: str) -> np.ndarray:
    if isinstance(value, str):
        return np.array(parse_triplet_mm(value, flag))
    try:
        arr = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        arr = np.zeros(0)
    if arr.shape != (3,) or not np.isfinite(arr).all():
        raise ParameterError(f"{flag} {value!r} is not allowed: must be three finite numbers X,Y,Z [mm]")
    return arr


def _is_numbers(value: Any) -> bool:
    if isinstance(value, list):
        return all(_is_numbers(v) for v in value)
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _toml_array(where: str, key: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    """A finite float array of `shape` from the TOML, else InputFileError."""
    arr = None
    if isinstance(value, list) and _is_numbers(value):
        try:
            arr = np.asarray(value, dtype=np.float64)
        except ValueError:  # ragged
            arr = None
    if arr is None or arr.shape != shape or not np.isfinite(arr).all():
        want = "x".join(str(s) for s in shape)
        raise InputFileError(f"{where}: {key} = {value!r} is not allowed: must be {want} finite numbers")
    return arr


def _check_pose(where: str, err: type, tissue: TriangleMesh, entry: np.ndarray,
                toward: np.ndarray, toward_key: str) -> np.ndarray:
    """Unit entry direction [-] after checking the pose against the tissue [m]."""
    axis = toward - entry
    length = float(np.linalg.norm(axis))
    if length < 1e-9:
        raise err(f"{where}: {toward_key} equals the entry point; they must differ")
    lo, hi = tissue.bounds
    if np.any(entry < lo - ENTRY_MARGIN) or np.any(entry > hi + ENTRY_MARGIN):
        raise err(
            f"{where}: entry point {np.round(entry * 1e3, 3).tolist()} mm lies outside the tissue "
            f"bounds {np.round(lo * 1e3, 1).tolist()}..{np.round(hi * 1e3, 1).tolist()} mm "
            f"(+{ENTRY_MARGIN * 1e3:.0f} mm margin)"
        )
    return axis / length


def _from_folder(folder: Path, units: str | None, entry_mm, toward_mm) -> Anatomy:
    toml_path = folder / TOML_NAME
    where = f"anatomy file '{toml_path}'"
    if not toml_path.exists():
        raise InputFileError(f"anatomy folder '{folder}' has no {TOML_NAME}")
    if not (folder / TISSUE_NAME).is_file() and not (folder / SCORED_NAME).is_file():
        raise InputFileError(f"anatomy folder '{folder}' has neither {TISSUE_NAME} nor {SCORED_NAME}")
    text = read_text(toml_path, "anatomy file")
    try:
        cfg = tomllib.loads(text)
    except (tomllib.TOMLDecodeError, RecursionError) as exc:
        raise InputFileError(f"{where} is not valid TOML: {' '.join(str(exc).split())}") from None
    unknown = sorted(set(cfg) - set(TOML_KEYS))
    if unknown:
        raise InputFileError(f"{where}: unknown keys {unknown}; allowed: {', '.join(TOML_KEYS)}")
    file_units = cfg.get("units", "mm")
    if not isinstance(file_units, str) or file_units not in UNIT_SCALE:
        raise InputFileError(f"{where}: units = {file_units!r} is not allowed: use 'mm' or 'm'")
    units = file_units if units is None else units
    scale = check_units(units)
    scored_path = folder / SCORED_NAME
    scored = load_mesh(scored_path, units) if scored_path.is_file() else None
    # A folder with only the cropped surface (larynx2_c2): that open surface is both the
    # collision surface and the scored one.
    tissue = load_mesh(folder / TISSUE_NAME, units) if (folder / TISSUE_NAME).is_file() else scored
    scored = tissue if scored is None else scored
    if (entry_mm is None) != (toward_mm is None):
        raise ParameterError(f"give both --entry-mm and --toward-mm, or neither, for '{folder}'")
    if entry_mm is not None:
        entry = _flag_triplet(entry_mm, "--entry-mm") * 1e-3
        toward = _flag_triplet(toward_mm, "--toward-mm") * 1e-3
        direction = _check_pose(f"'{folder}'", ParameterError, tissue, entry, toward, "--toward-mm")
    else:
        for key in ("entry_point", "tip_base"):
            if key not in cfg:
                raise InputFileError(f"{where} has no {key} (3 numbers, in {units})")
        entry = _toml_array(where, "entry_point", cfg["entry_point"], (3,)) * scale
        toward = _toml_array(where, "tip_base", cfg["tip_base"], (3,)) * scale
        direction = _check_pose(where, InputFileError, tissue, entry, toward, "tip_base")
    q0 = np.zeros(6)
    if "initial_configuration" in cfg:
        q0 = _toml_array(where, "initial_configuration", cfg["initial_configuration"], (6,))
    fiducials = None
    if "fiducials" in cfg:
        fiducials = _toml_array(where, "fiducials", cfg["fiducials"], (4, 3)) * scale
    return Anatomy(
        name=folder.name, tissue=tissue, scored=scored, entry_point=entry,
        entry_direction=direction, start_configuration=q0, fiducials=fiducials,
        source=str(folder),
    )


def _from_mesh(path: Path, units: str | None, entry_mm, toward_mm) -> Anatomy:
    if entry_mm is None or toward_mm is None:
        raise ParameterError(f"bare mesh '{path}' has no entry pose: {_POSE_HINT} (in mm)")
    entry = _flag_triplet(entry_mm, "--entry-mm") * 1e-3
    toward = _flag_triplet(toward_mm, "--toward-mm") * 1e-3
    tissue = load_mesh(path, "mm" if units is None else units)
    direction = _check_pose(f"'{path}'", ParameterError, tissue, entry, toward, "--toward-mm")
    return Anatomy(
        name=path.stem, tissue=tissue, scored=tissue, entry_point=entry,
        entry_direction=direction, source=str(path),
    )


def load_anatomy(spec: str, units: str | None = None,
                 entry_mm: Sequence[float] | str | None = None,
                 toward_mm: Sequence[float] | str | None = None) -> Anatomy:
    """The anatomy named by `spec` (phantom name, scan folder, anatomy.toml or mesh file).

    units: "mm" or "m", overriding anatomy.toml's (a bare mesh defaults to "mm").
    entry_mm, toward_mm: entry point and a point on the endoscope axis ahead of it
        [mm]; needed for a bare mesh, optional for a folder (they replace the TOML's).
    """
    if units is not None:
        check_units(units)
    names = _phantom_names()
    if spec in names:
        if units is not None or entry_mm is not None or toward_mm is not None:
            raise ParameterError(
                f"built-in phantom {spec!r} takes no --units, --entry-mm or --toward-mm"
            )
        from larynx_sim.models.anatomy.phantom import build_phantom

        return build_phantom(spec)
    path = Path(spec).expanduser()
    if path.is_dir():
        return _from_folder(path.resolve(), units, entry_mm, toward_mm)
    if path.is_file():
        if path.name == TOML_NAME:
            return _from_folder(path.resolve().parent, units, entry_mm, toward_mm)
        if path.suffix.lower() in MESH_SUFFIXES:
            return _from_mesh(path.resolve(), units, entry_mm, toward_mm)
        raise InputFileError(
            f"anatomy '{spec}' is a file but not a mesh ({', '.join(MESH_SUFFIXES)}) "
            f"nor an {TOML_NAME}"
        )
    builtin = ", ".join(names) if names else "none available"
    raise InputFileError(
        f"anatomy '{spec}' is not a built-in phantom ({builtin}) nor an existing folder "
        "or mesh file"
    )
