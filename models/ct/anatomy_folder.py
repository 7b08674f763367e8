"""From a CT to an anatomy folder every command accepts: `import_airway` runs the
steps (read, threshold, airway component, surface, centerline and glottis, crop), and
`write_anatomy_folder` writes `tissue.stl` (the airway wall closed into a solid
WALL_THICKNESS thick, models.anatomy.tissue_wall), `tissue_cropped.stl` (the scored
region between planes normal to the centerline) and `anatomy.toml` (provenance in
`[source]`, the centerline and glottis in `[airway]`, and a provisional endoscope pose
on the centerline that `larynx-sim place` replaces with a checked one).

Files are in mm, RAS (as 3D Slicer writes its STL).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import json
from pathlib import Path

import numpy as np

from larynx_sim.models.anatomy.airway_axis import AirwayAxis, airway_axis, crop_between
from larynx_sim.models.anatomy.loader import SCORED_NAME, TISSUE_NAME, TOML_NAME
from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.models.anatomy.tissue_wall import build_tissue_wall
from larynx_sim.models.ct.airway import AirwayComponent, air_mask, check_spacing, label_air_mask, select_airway
from larynx_sim.models.ct.surface import airway_surface, check_edge
from larynx_sim.models.ct.threshold import ThresholdChoice, check_threshold, histogram_threshold
from larynx_sim.models.ct.volume import CtVolume, file_sha256, read_ct, read_label
from larynx_sim.models.endoscope.endoscope_spec import EndoscopeDesign
from larynx_sim.models.errors import ParameterError

WALL_THICKNESS = 2.0e-3  # [m] of tissue behind the airway wall in tissue.stl
CROP_RANGE_MM = (1.0, 200.0)
PROVISIONAL_HEIGHT = 25.0e-3  # [m] above the glottis: the middle of place's 10-40 mm envelope
RAS_SUPERIOR = np.array([0.0, 0.0, 1.0])
_EXTRA_LIBRARIES = {"SimpleITK": "simpleitk", "scikit-image": "scikit_image",
                    "fast-simplification": "fast_simplification"}


@dataclass(frozen=True)
class ImportParams:
    """What `import-ct` was asked: threshold [HU] (None: from the histogram), seed (RAS
    [mm]) or label map (its air value), surface edge [mm], crop below and above the
    glottis [mm], DICOM series."""

    threshold_hu: float | None = None
    seed_mm: tuple[float, float, float] | None = None
    label: str | None = None
    label_value: int = 0
    edge_mm: float = 1.0
    crop_below_mm: float = 20.0
    crop_above_mm: float = 30.0
    series: str | None = None

    def __post_init__(self) -> None:
        if self.threshold_hu is not None:
            object.__setattr__(self, "threshold_hu", check_threshold(self.threshold_hu))
        check_edge(self.edge_mm)
        for name in ("crop_below_mm", "crop_above_mm"):
            value = getattr(self, name)
            if not (np.isfinite(value) and CROP_RANGE_MM[0] <= value <= CROP_RANGE_MM[1]):
                raise ParameterError(f"--{name.replace('_', '-')} {value!r} is not allowed: must be in "
                                     f"[{CROP_RANGE_MM[0]:g}, {CROP_RANGE_MM[1]:g}] mm")
        if self.label is not None and (self.threshold_hu is not None):
            raise ParameterError("--label and --threshold-hu exclude each other: a label map says where the air is")


@dataclass
class ImportedAirway:
    """What the import made: the airway wall (open tube) and its closed solid, the
    scored crop, the axis, and the provenance table."""

    wall: TriangleMesh
    solid: TriangleMesh
    cropped: TriangleMesh
    axis: AirwayAxis
    source: dict = field(default_factory=dict)


def _component(ct: CtVolume, params: ImportParams) -> tuple[AirwayComponent, ThresholdChoice | None, dict]:
    extra: dict = {}
    if params.label is not None:
        labels = read_label(params.label, ct)
        extra = {"label": str(Path(params.label).resolve()), "label_sha256": file_sha256([Path(params.label)]),
                 "label_value": int(params.label_value)}
        # the mask goes straight in: select_airway frees it once labelled (no reference is kept here)
        return select_airway(ct, label_air_mask(labels.voxels, params.label_value), params.seed_mm,
                             what=f"labelled {params.label_value}"), None, extra
    if params.threshold_hu is not None:
        choice = ThresholdChoice(hu=params.threshold_hu, method="--threshold-hu")
    else:
        choice = histogram_threshold(ct.voxels)
    return select_airway(ct, air_mask(ct.voxels, choice.hu), params.seed_mm, what=f"below {choice.hu:g} HU"), \
        choice, extra


def import_airway(scan: str | Path, params: ImportParams = ImportParams()) -> ImportedAirway:
    """The anatomy of the CT `scan` (module doc)."""
    ct = read_ct(scan, params.series)
    check_spacing(ct)
    component, choice, extra = _component(ct, params)
    wall = airway_surface(ct, component, None if choice is None else choice.hu, params.edge_mm)
    axis = airway_axis(wall, RAS_SUPERIOR)
    cropped = crop_between(wall, axis, params.crop_below_mm * 1e-3, params.crop_above_mm * 1e-3)
    solid = build_tissue_wall(wall, axis.points[len(axis.points) // 2], WALL_THICKNESS)
    source = {"file": ct.source, "sha256": ct.sha256, "kind": ct.kind, "size_voxels": list(ct.shape_ijk),
              "spacing_mm": [round(float(s), 6) for s in ct.spacing],
              "origin_lps_mm": [round(float(s), 6) for s in ct.origin],
              "direction": [round(float(s), 6) for s in ct.direction.ravel()]}
    if choice is not None:
        source.update({"threshold_hu": choice.hu, "threshold_method": choice.method})
        if choice.air_peak_hu is not None:
            source.update({"air_peak_hu": choice.air_peak_hu, "tissue_peak_hu": choice.tissue_peak_hu})
    source.update(extra)
    source.update({"component": component.chosen_by, "component_voxels": component.voxels,
                   "component_volume_mm3": round(component.volume_mm3, 1), "air_components": component.n_components,
                   "outside_air_components": component.n_outside,
                   "surface": "marching cubes (scikit-image), Taubin smoothing (lambda 0.5, mu -0.53, 20 "
                              f"iterations), quadric decimation to {params.edge_mm:g} mm edges",
                   "edge_mm": params.edge_mm, "wall_mm": WALL_THICKNESS * 1e3,
                   "crop_below_mm": params.crop_below_mm, "crop_above_mm": params.crop_above_mm})
    return ImportedAirway(wall=wall, solid=solid, cropped=cropped, axis=axis, source=source)


def provisional_pose(axis: AirwayAxis, design: EndoscopeDesign = EndoscopeDesign()) -> tuple[np.ndarray, np.ndarray]:
    """Entry point and a point ahead on the axis [m]: the tip face PROVISIONAL_HEIGHT above
    the glottis on the centerline, the scope along it."""
    tip, up = axis.station_at(PROVISIONAL_HEIGHT)
    entry = tip - (design.base_offset - design.bending_length - design.tip_length) * up
    return entry, entry - 10e-3 * up


def toml_value(value) -> str:
    """A TOML value: a string, a number, or a (nested) list of numbers on one line."""
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return repr(round(float(value), 6))


def toml_table(name: str, table: dict) -> str:
    """`[name]` and its keys, one a line; a list of lists puts one row on a line; nested
    tables follow as `[name.key]`."""
    lines, nested = [f"[{name}]"], []
    for key, value in table.items():
        if isinstance(value, dict):
            nested.append(toml_table(f"{name}.{key}", value))
        elif isinstance(value, list) and value and isinstance(value[0], list):
            lines.append(f"{key} = [\n" + "".join(f"    {toml_value(row)},\n" for row in value) + "]")
        else:
            lines.append(f"{key} = {toml_value(value)}")
    return "\n".join(lines) + "\n" + "".join("\n" + n for n in nested)


def versions() -> dict:
    """models.files.provenance.versions() and the CT libraries'."""
    from importlib.metadata import PackageNotFoundError, version

    from larynx_sim.models.files.provenance import versions as base_versions

    out = {k: v for k, v in base_versions().items() if k != "git_revision" and v is not None}
    for distribution, key in _EXTRA_LIBRARIES.items():
        try:
            out[key] = version(distribution)
        except PackageNotFoundError:
            pass
    return out


def anatomy_toml_text(name: str, imported: ImportedAirway, entry: np.ndarray, toward: np.ndarray) -> str:
    """The anatomy.toml of an imported airway (module doc)."""
    s = imported.source
    fmt = lambda p: toml_value([round(float(x), 3) for x in np.asarray(p) * 1e3])  # noqa: E731
    head = (f"# {name}: airway imported from a CT by `larynx-sim import-ct` ({s['kind']}, SHA-256 in [source]).\n"
            f"# tissue.stl: the airway wall closed into a solid {WALL_THICKNESS * 1e3:g} mm thick;\n"
            f"# tissue_cropped.stl: the scored region, {s['crop_below_mm']:g} mm below to {s['crop_above_mm']:g} mm "
            "above the glottis\n# between planes normal to the centerline. Millimetres, RAS (as 3D Slicer writes "
            "its STL).\n"
            'units = "mm"\n\n'
            f"# Endoscope placement, provisional: the tip face {PROVISIONAL_HEIGHT * 1e3:g} mm above the glottis on "
            "the centerline,\n# the scope along it; not checked for clearance. `larynx-sim place --anatomy DIR` "
            "finds a checked one.\n"
            f"entry_point = {fmt(entry)}\ntip_base = {fmt(toward)}\n\n"
            "# [endoscope curvature 1/m, endoscope roll rad, endoscope advance m,\n"
            "#  tendon displacement m, fiber roll rad, fiber advance m]\n"
            "initial_configuration = [0, 0, 0, 0, 0, 0]\n\n")
    source = dict(s)
    source["versions"] = versions()
    return head + toml_table("source", source) + "\n" + toml_table("airway", imported.axis.to_toml_table())


def stl_bytes(mesh: TriangleMesh) -> bytes:
    """A binary STL of `mesh` in mm."""
    import trimesh

    return trimesh.Trimesh(mesh.vertices * 1e3, mesh.faces, process=False).export(file_type="stl")


def write_anatomy_folder(folder: Path, name: str, imported: ImportedAirway) -> None:
    """tissue.stl, tissue_cropped.stl and anatomy.toml into `folder` (a staging folder)."""
    from larynx_sim.models.files.atomic_files import atomic_write_bytes, atomic_write_text

    entry, toward = provisional_pose(imported.axis)
    atomic_write_bytes(folder / TISSUE_NAME, stl_bytes(imported.solid))
    atomic_write_bytes(folder / SCORED_NAME, stl_bytes(imported.cropped))
    atomic_write_text(folder / TOML_NAME, anatomy_toml_text(name, imported, entry, toward))
