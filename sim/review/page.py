"""The design-review page of a results folder: `write_report(DIR)` writes DIR/report.html
for a `coverage`, `sweep` or `phantom` folder (found by its coverage.json, sweep.json or
phantom.json).

It reads what the folder holds: the JSON document, the per-run PLY maps (a sweep's:
the maps its jobs/ entries hold, analysis.coverage_map.face_map, on each anatomy's scored surface;
decimated for the page above `max_faces` faces per anatomy: analysis.report.mesh), the anatomy's entry
pose where its source still loads, tip poses of a phantom experiment, and the videos and
stills beside it (MP4s checked for H.264, which browsers play). A sweep's design points
are also written as design TOMLs in DIR/designs/ for the page to link. Everything is
written atomically; the page needs no network (plotly.js is inside it).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import json
import os
from pathlib import Path
import re

import numpy as np

from larynx_sim.analysis.coverage_map import read_coverage_map
from larynx_sim.analysis.report import page as report_page
from larynx_sim.analysis.report import sections as report_sections
from larynx_sim.analysis.report.figures import run_label
from larynx_sim.analysis.report.mesh import decimate, face_states
from larynx_sim.analysis.report.params import MAX_DRAWN_POSES, MAX_FACES, MAX_FACES_RANGE, REPORT_FILE
from larynx_sim.analysis.report.sections import MapRun, TissueMaps
from larynx_sim.models.endoscope.instrument_choice import run_stem
from larynx_sim.models.errors import InputFileError, LarynxSimError, ParameterError
from larynx_sim.models.files.atomic_files import atomic_write_text
from larynx_sim.models.files.input_files import RESULT_LIMIT, read_text

DESIGNS = "designs"  # DIR/designs/<NN>_<label>.toml of a sweep
KINDS = {"coverage": "coverage.json", "sweep": "sweep.json", "phantom": "phantom.json"}
_MEDIA_DEPTH, _MEDIA_MAX = 3, 200  # how deep and how many videos and stills are looked for
_SKIP_FOLDERS = {"jobs", DESIGNS}


@dataclass(frozen=True)
class ReportResult:
    """What was written: the page, its kind, its size [bytes] and the notes on it."""

    path: Path
    kind: str
    size: int
    notes: tuple[str, ...]


def folder_kind(folder: Path) -> str:
    """Which results folder `folder` is; InputFileError where it is none."""
    if not folder.is_dir():
        raise InputFileError(f"results folder {str(folder)!r} does not exist or is not a folder")
    for kind, name in KINDS.items():
        if (folder / name).is_file():
            return kind
    raise InputFileError(f"{str(folder)!r} is not a coverage, sweep or phantom results folder: it holds none of "
                         f"{', '.join(KINDS.values())}")


def _document(path: Path) -> dict:
    text = read_text(path, "results document", limit=RESULT_LIMIT)
    try:
        document = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise InputFileError(f"{str(path)!r} cannot be read as JSON: {exc}") from None
    if not isinstance(document, dict):
        raise InputFileError(f"{str(path)!r} is not a larynx-sim results document (not a JSON object)")
    return document


def _entry_pose(source: str) -> tuple[tuple[np.ndarray, np.ndarray], ...] | str:
    """The anatomy's entry pose ((point, direction),), or why it is not drawn."""
    from larynx_sim.sim.scene.builder import SceneDescription, load_scene_anatomy

    try:  # the per-process cache: coverage and sweep write the page after loading it
        anatomy = load_scene_anatomy(SceneDescription(anatomy=source))
    except (LarynxSimError, OSError) as exc:
        return f"entry pose of {source} not drawn: {' '.join(str(exc).split())}"
    return ((np.asarray(anatomy.entry_point, float), np.asarray(anatomy.entry_direction, float)),)


def _run_stems(document: dict) -> list[str]:
    """The PLY stem of each run, in order: anatomy_<fiber slug>[_seedN], as
    CoverageBatch.stems names them (models.endoscope.instrument_choice.run_stem)."""
    runs = document["runs"]
    several = len(document["parameters"].get("seeds", [])) > 1
    return [run_stem(r["anatomy"], r["fiber"], r["seed"] if several else None, several) for r in runs]


def _maps(folder: Path, entries: Sequence[tuple[str, str, str, str]], max_faces: int,
          tip_poses: tuple | None = None) -> tuple[TissueMaps | None, str | None]:
    """Tissue maps of (label, anatomy name, anatomy source, PLY stem) entries whose
    PLY exists; runs of one anatomy share its mesh. (None, why) where none exists."""
    present = [e for e in entries if (folder / f"{e[3]}.ply").is_file()]
    if not present:
        return None, f"no coverage map in {folder}: expected {entries[0][3] if entries else 'a'}.ply"
    notes = [f"no map for {label}: {stem}.ply is missing" for label, _, _, stem in entries
             if (label, stem) not in {(p[0], p[3]) for p in present}]
    names = list(dict.fromkeys(e[1] for e in present))
    geometry, rows, runs = {}, {name: [] for name in names}, []
    for label, name, _, stem in present:
        mapped = read_coverage_map(folder / f"{stem}.ply")
        if name not in geometry:
            geometry[name] = mapped
        elif len(mapped.faces) != len(geometry[name].faces) or not np.array_equal(mapped.faces, geometry[name].faces):
            raise InputFileError(f"{stem}.ply and the other maps of {name} differ in their mesh: one anatomy's "
                                 f"maps must share it")
        runs.append(MapRun(label, names.index(name), len(rows[name])))
        rows[name].append(face_states(mapped.hits, mapped.covered))
    sources = {name: next(e[2] for e in present if e[1] == name) for name in names}
    return _tissue_maps(geometry, sources, rows, runs, notes, max_faces, tip_poses), None


def _tissue_maps(geometry: dict, sources: dict[str, str], rows: dict[str, list], runs: list[MapRun], notes: list,
                 max_faces: int, tip_poses: tuple | None = None) -> TissueMaps:
    """TissueMaps of per-anatomy meshes (`geometry`: name -> an object with vertices [m]
    and faces), their sources, state rows and runs, each anatomy decimated to
    `max_faces` for the page."""
    names = list(geometry)
    meshes, poses = [], []
    for name in names:
        mesh = decimate(geometry[name].vertices, geometry[name].faces, np.stack(rows[name]), max_faces)
        if mesh.decimated:
            notes.append(f"{name}: {mesh.original_faces} faces drawn as {len(mesh.faces)} (vertex clustering for "
                         f"the page; merged faces take their highest state; the table counts every face)")
        meshes.append(mesh)
        if tip_poses is not None:
            poses.append(_thinned(tip_poses, notes))
        else:
            pose = _entry_pose(sources[name])
            if isinstance(pose, str):
                notes.append(pose)
                pose = ()
            poses.append(pose)
    return TissueMaps(tuple(names), tuple(meshes), tuple(poses), tuple(runs), tuple(notes),
                      "entry pose" if tip_poses is None else "tip poses")


def _sweep_maps(folder: Path, document: dict, max_faces: int) -> tuple[TissueMaps | None, str | None, dict]:
    """The tissue maps of a sweep: per design, anatomy and fiber its first seed's job
    whose jobs/<key>.json holds a map (analysis.coverage_map.face_map) on its anatomy's scored
    surface; (maps or None, why none, design label -> its first run's index)."""
    from larynx_sim.analysis.coverage_map import JOBS, map_masks
    from larynx_sim.sim.scene.builder import SceneDescription, load_scene_anatomy

    firsts = {}
    for job in document["jobs"]:
        firsts.setdefault((job["design"], job["anatomy"], job["fiber"]), job)
    geometry, sources, rows, runs, notes, first_run = {}, {}, {}, [], [], {}
    for (design, name, fiber), job in firsts.items():
        label = f"{design} / {name} / {fiber}"
        try:
            entry = json.loads(read_text(folder / JOBS / f"{job['key']}.json", "job record", limit=RESULT_LIMIT))
            if "map" not in entry:
                notes.append(f"no map for {label}: jobs/{job['key']}.json holds none (an earlier larynx-sim's)")
                continue
            reached, covered = map_masks(entry["map"])
            if name not in geometry:
                geometry[name] = load_scene_anatomy(SceneDescription(anatomy=job["anatomy_source"])).scored
                sources[name], rows[name] = job["anatomy_source"], []
            if len(reached) != len(geometry[name].faces):
                raise ValueError(f"{len(reached)} faces, the scored surface of {name} has {len(geometry[name].faces)}")
        except (OSError, ValueError, KeyError, TypeError, LarynxSimError) as exc:
            notes.append(f"no map for {label}: {type(exc).__name__}: {' '.join(str(exc).split())}")
            continue
        first_run.setdefault(design, len(runs))
        runs.append(MapRun(label, list(geometry).index(name), len(rows[name])))
        rows[name].append(face_states(reached, covered))
    if not runs:
        return None, "no map in this sweep's jobs/ (a sweep of an earlier larynx-sim stores none)", {}
    return _tissue_maps(geometry, sources, rows, runs, notes, max_faces), None, first_run


def video_codec(path: Path) -> str:
    """The codec of the first video stream of `path` (e.g. 'h264'), via PyAV."""
    import av

    with av.open(str(path)) as container:
        if not container.streams.video:
            return "no video stream"
        return container.streams.video[0].codec_context.name


def find_media(folder: Path, skip: Sequence[str] = ()) -> list[tuple[str, str, str | None]]:
    """Videos (.mp4) and stills (.png) in `folder` and its subfolders (3 deep, not jobs/),
    as (relative path, kind, note): an MP4 that is not H.264 is noted (browsers may not
    play it)."""
    found = []
    for root, folders, files in os.walk(folder):
        here = Path(root)
        depth = len(here.relative_to(folder).parts)
        folders[:] = sorted(f for f in folders if depth < _MEDIA_DEPTH and f not in _SKIP_FOLDERS
                            and not f.startswith("."))
        for name in sorted(files):
            relative = (here / name).relative_to(folder).as_posix()
            if relative in skip or name.startswith("."):
                continue
            if name.lower().endswith(".mp4"):
                try:
                    codec = video_codec(here / name)
                    remark = None if codec == "h264" else f"{codec}, not H.264: browsers may not play it"
                except Exception as exc:  # PyAV raises its own error types for a damaged file
                    remark = f"cannot be read: {' '.join(str(exc).split())}"
                found.append((relative, "video", remark))
            elif name.lower().endswith(".png"):
                found.append((relative, "image", None))
        if len(found) >= _MEDIA_MAX:
            return found[:_MEDIA_MAX]
    return found


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9.-]+", "_", text).strip("_") or "design"


def design_tomls(document: dict) -> dict[str, tuple[str, str]]:
    """Per design label of a sweep, its TOML's path relative to DIR (designs/NN_<label>.toml)
    and its text."""
    import tomli_w

    tomls = {}
    for index, design in enumerate(document["designs"]):
        header = f"# design {design['label']!r} of study {document['study']['name']!r} (larynx-sim sweep)\n"
        tomls[design["label"]] = (f"{DESIGNS}/{index:02d}_{_slug(design['label'])}.toml",
                                  header + tomli_w.dumps(design["design"]))
    return tomls


def _job_links(folder: Path, document: dict) -> dict[str, list[tuple[str, str]]]:
    links: dict[str, list[tuple[str, str]]] = {}
    for job in document["jobs"]:
        relative = f"jobs/{job['key']}.json"
        if (folder / relative).is_file():
            links.setdefault(job["design"], []).append((f"{job['anatomy']} / {job['fiber']} / seed {job['seed']}",
                                                        relative))
    return links


def _thinned(poses: tuple, notes: list) -> tuple:
    """At most MAX_DRAWN_POSES of `poses`, evenly spaced along the file (first and last
    kept), with a note where some are left out."""
    if len(poses) <= MAX_DRAWN_POSES:
        return poses
    keep = np.unique(np.linspace(0, len(poses) - 1, MAX_DRAWN_POSES).round().astype(int))
    notes.append(f"{len(keep)} of the {len(poses)} tip poses drawn (evenly spaced along the file; the numbers "
                 f"count every pose)")
    return tuple(poses[i] for i in keep)


def _tip_poses(folder: Path) -> tuple | None:
    from larynx_sim.models.endoscope.tracked_poses import read_tip_poses

    path = folder / "tip_poses_mesh.csv"
    if not path.is_file():
        return None
    poses = read_tip_poses(path)
    return tuple(zip(poses.positions, poses.directions))


def report_html(folder: str | os.PathLike, max_faces: int = MAX_FACES) -> tuple[str, str, tuple[str, ...]]:
    """The page of `folder` (its kind, the HTML, notes), nothing written."""
    return _report(folder, max_faces)[:3]


def _report(folder: str | os.PathLike, max_faces: int) -> tuple[str, str, tuple[str, ...], dict[str, str]]:
    """The page of `folder`: its kind, the HTML, notes, and the files it links that go
    beside it (a sweep's design TOMLs: path relative to `folder` -> text)."""
    if not MAX_FACES_RANGE[0] <= max_faces <= MAX_FACES_RANGE[1]:
        raise ParameterError(f"--max-faces {max_faces} is not allowed: must be in [{MAX_FACES_RANGE[0]}, "
                             f"{MAX_FACES_RANGE[1]}] (faces per anatomy on the page)")
    folder = Path(folder)
    kind = folder_kind(folder)
    document = _document(folder / KINDS[kind])
    beside = {}
    try:
        if kind == "coverage":
            several = len(document["parameters"].get("seeds", [])) > 1
            entries = [(run_label(r, several), r["anatomy"], r["anatomy_source"], stem)
                       for r, stem in zip(document["runs"], _run_stems(document))]
            maps, missing = _maps(folder, entries, max_faces)
            body = report_sections.coverage_body(document, maps, find_media(folder), missing)
            title = f"Coverage: {', '.join(dict.fromkeys(r['anatomy'] for r in document['runs']))}"
        elif kind == "sweep":
            maps, missing, design_runs = _sweep_maps(folder, document, max_faces)
            tomls = design_tomls(document)
            beside = dict(tomls.values())
            body = report_sections.sweep_body(document, {label: toml[0] for label, toml in tomls.items()},
                                              _job_links(folder, document),
                                              find_media(folder, skip=document.get("plots", [])),
                                              maps, missing, design_runs)
            title = f"Design study: {document['study']['name']}"
        else:
            stem = f"{document['anatomy']}_phantom"
            maps, missing = _maps(folder, [("phantom experiment", document["anatomy"],
                                            document["parameters"].get("anatomy_source", document["anatomy"]),
                                            stem)], max_faces, tip_poses=_tip_poses(folder) or ())
            body = report_sections.phantom_body(document, maps, find_media(folder), missing)
            title = f"Phantom experiment: {document['anatomy']}"
    except (KeyError, TypeError) as exc:
        raise InputFileError(f"{str(folder / KINDS[kind])!r} lacks what a {kind} document holds "
                             f"({type(exc).__name__}: {exc}): was it written by this larynx-sim?") from None
    html = report_page.page(title, report_sections.subtitle(kind, document), body)
    return kind, html, maps.notes if maps else (), beside


def write_report(folder: str | os.PathLike, max_faces: int = MAX_FACES) -> ReportResult:
    """Write `folder`/report.html (atomically; a sweep's design TOMLs beside it, which the
    page links) and return what was written."""
    kind, html, notes, beside = _report(folder, max_faces)
    if beside:
        (Path(folder) / DESIGNS).mkdir(exist_ok=True)
    for relative, text in beside.items():
        atomic_write_text(Path(folder) / relative, text)
    path = atomic_write_text(Path(folder) / REPORT_FILE, html)
    return ReportResult(path, kind, path.stat().st_size, notes)
