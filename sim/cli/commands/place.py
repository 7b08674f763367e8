"""`larynx-sim place --anatomy A [--out FILE]`: automatic endoscope placement (sim.planning.placement)."""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path
import sys
import tempfile
import time

from larynx_sim.sim.cli.options import print_json


def _pair(text: str, flag: str) -> tuple[float, float]:
    from larynx_sim.models.errors import ParameterError

    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError:
        raise ParameterError(f"{flag} {text!r} is not allowed: must be MIN,MAX [mm]") from None
    return lo, hi


def _phantom_folder(name: str, folder: Path) -> None:
    """A built-in phantom as an anatomy folder (its meshes and its entry pose)."""
    from larynx_sim.models.anatomy.loader import SCORED_NAME, TISSUE_NAME, TOML_NAME, load_anatomy
    from larynx_sim.models.ct.anatomy_folder import stl_bytes, toml_value

    anatomy = load_anatomy(name)
    (folder / TISSUE_NAME).write_bytes(stl_bytes(anatomy.tissue))
    (folder / SCORED_NAME).write_bytes(stl_bytes(anatomy.scored))
    mm = lambda p: toml_value([round(float(x), 4) for x in p * 1e3])  # noqa: E731
    (folder / TOML_NAME).write_text(
        f"# {name}: the built-in phantom's surfaces, written by `larynx-sim place` (no region labels)\n"
        f'units = "mm"\n\n# the phantom\'s own entry pose\nentry_point = {mm(anatomy.entry_point)}\n'
        f"tip_base = {mm(anatomy.entry_point + 10e-3 * anatomy.entry_direction)}\n"
        f"initial_configuration = {toml_value([float(x) for x in anatomy.start_configuration])}\n", encoding="utf-8")


def _placement_table(result, how_axis: str, params, wall_s: float) -> dict:
    p = result.pose
    confirmed = [e for e in result.estimates if any(e is c for c in result.confirmed)]
    estimates = [e for e in result.estimates if all(e is not c for c in confirmed)]
    scored = [e for e in estimates if e.area_cm2 is not None]
    best = max(scored, key=lambda e: e.area_cm2).area_cm2 if scored else None
    contenders = {}
    for c in confirmed:  # TOML has no null: a refused run says so
        name = "existing" if c.pose is result.existing else f"searched_{sum(k.startswith('s') for k in contenders) + 1}"
        contenders[name] = {"height_above_glottis_mm": round(c.pose.height * 1e3, 2),
                            "steerable_paper_cm2": "refused" if c.area_cm2 is None else round(c.area_cm2, 3)}
    return {"method": "larynx-sim place: geometric candidates, cheap coverage estimates, full runs of two contenders",
            "airway_axis": how_axis,
            "margin_mm": params.margin_mm, "above_glottis_mm": list(params.above_mm),
            "max_tilt_deg": params.max_tilt_deg,
            "height_above_glottis_mm": round(p.height * 1e3, 2), "tilt_deg": round(math.degrees(p.tilt), 2),
            "roll_deg": round(math.degrees(p.roll), 2), "clearance_mm": round(p.clearance * 1e3, 3),
            "clearance_capped": bool(p.clearance >= (params.margin_mm + 1.0) * 1e-3 - 1e-12),
            "glottis_angle_deg": round(math.degrees(p.glottis_angle), 2), "glottis_in_view": result.glottis_view,
            "start_penetration_mm": round(result.penetration * 1e3, 3),
            "poses_tried": result.candidates, "poses_clean": result.feasible,
            "estimates": len(estimates), "estimate_configs": params.estimate_configs,
            "estimate_rays": params.estimate_rays,
            "best_estimate_cm2": round(best, 3) if best is not None else "none",
            "existing_pose": result.existing_note, "kept_existing_pose": result.kept_existing,
            "contenders": contenders,
            "steerable_paper_cm2": round(result.confirmed_cm2, 3),
            "confirm": f"{params.confirm_configs} x {params.confirm_rays}, seed {params.seed}",
            "wall_s": round(wall_s, 1)}


def cmd_place(args: argparse.Namespace) -> int:
    from larynx_sim.models.anatomy.loader import SCORED_NAME, TISSUE_NAME, TOML_NAME, load_anatomy
    from larynx_sim.models.anatomy.phantom import PHANTOM_NAMES
    from larynx_sim.models.errors import InputFileError, ParameterError
    from larynx_sim.models.files.atomic_files import atomic_write_bytes, atomic_write_text, check_output_file
    from larynx_sim.models.files.input_files import read_text
    from larynx_sim.models.files.provenance import versions
    from larynx_sim.sim.planning.anatomy_pose import anatomy_axis, rewrite_pose
    from larynx_sim.sim.planning.placement import PlacementParams, place_endoscope

    params = PlacementParams(margin_mm=args.margin_mm, above_mm=_pair(args.above_glottis_mm, "--above-glottis-mm"),
                             max_tilt_deg=args.max_tilt_deg, estimate_configs=args.estimate_configs,
                             seed=args.seed, workers=args.workers)
    superior = None
    if args.superior_axis is not None:
        from larynx_sim.models.anatomy.loader import parse_triplet_mm

        superior = parse_triplet_mm(args.superior_axis, "--superior-axis")
        if max(abs(v) for v in superior) == 0.0:
            raise ParameterError(f"--superior-axis {args.superior_axis!r} is not allowed: it must not be 0,0,0")
    phantom = args.anatomy in PHANTOM_NAMES
    if phantom and args.out is None:
        raise ParameterError(f"--anatomy {args.anatomy} is built in: give --out FILE for the anatomy.toml to write "
                             "(the phantom's meshes go beside it)")
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="larynx-sim-place-") as scratch:
        if phantom:
            folder = Path(scratch)
            _phantom_folder(args.anatomy, folder)
        else:
            folder = Path(args.anatomy).expanduser().resolve()
            if folder.is_file() and folder.name == TOML_NAME:
                folder = folder.parent
            if not folder.is_dir():
                raise InputFileError(f"--anatomy '{args.anatomy}' is not an anatomy folder (anatomy.toml and "
                                     "tissue.stl or tissue_cropped.stl) nor a built-in phantom")
        target = Path(args.out) if args.out else folder / TOML_NAME
        if target.name != TOML_NAME:  # a folder's pose file has this name: any other would be read by nothing
            raise ParameterError(f"--out {args.out!r} is not allowed: it must be a file named {TOML_NAME} "
                                 "(the meshes go beside it, making the folder every command reads)")
        check_output_file(target)
        anatomy = load_anatomy(str(folder))
        if phantom:  # named as the user named it, not after the scratch folder
            anatomy = dataclasses.replace(anatomy, name=args.anatomy)
        axis, how_axis = anatomy_axis(anatomy, folder, superior)
        bar = None
        if not args.quiet and not args.json and sys.stderr.isatty():
            from tqdm import tqdm

            bar = tqdm(total=None, desc="place: coverage estimates", unit="run", file=sys.stderr)
        try:
            result = place_endoscope(str(folder), anatomy, axis, params, progress=bar.update if bar else None)
        finally:
            if bar is not None:
                bar.close()
        wall_s = time.perf_counter() - start
        pose = result.pose
        table = _placement_table(result, how_axis, params, wall_s)
        text = rewrite_pose(read_text(folder / TOML_NAME, "anatomy file"), pose.entry * 1e3, pose.toward * 1e3,
                            pose.start, table, "before `larynx-sim place`:")
        if target.resolve().parent != folder:
            for name in (TISSUE_NAME, SCORED_NAME):
                if (folder / name).is_file():
                    atomic_write_bytes(target.parent / name, (folder / name).read_bytes())
        atomic_write_text(target, text)
    document = {"anatomy": args.anatomy, "out": str(target),
                "entry_point_mm": [round(float(x), 3) for x in pose.entry * 1e3],
                "tip_base_mm": [round(float(x), 3) for x in pose.toward * 1e3],
                "initial_configuration": list(pose.start), **table, "versions": versions()}
    if args.json:
        print_json(document)
        return 0
    print(f"{args.anatomy if phantom else anatomy.name}: airway axis {how_axis}; glottis at "
          f"{[round(float(x), 2) for x in axis.glottis_point * 1e3]} mm, {axis.glottis_area * 1e6:.1f} mm2")
    print(f"searched {result.candidates} poses, {result.feasible} clean (>= {params.margin_mm:g} mm) with the "
          f"glottis in view; {table['estimates']} coverage estimates; the anatomy's own pose: "
          f"{result.existing_note}")
    runs = ", ".join(f"{name} ({c['height_above_glottis_mm']:.0f} mm above) {c['steerable_paper_cm2']}"
                     for name, c in table["contenders"].items())
    print(f"full runs: {runs}; kept {'the existing pose' if result.kept_existing else 'the searched pose'}")
    print(f"pose: entry {document['entry_point_mm']} mm, toward {document['tip_base_mm']} mm, roll "
          f"{table['roll_deg']:g} deg; tip {table['height_above_glottis_mm']:.1f} mm above the glottis, "
          f"{table['tilt_deg']:.0f} deg from the centerline; clearance "
          f"{'>= ' if table['clearance_capped'] else ''}{table['clearance_mm']:.2f} mm, start contact "
          f"{table['start_penetration_mm']:.2f} mm; glottis {table['glottis_angle_deg']:.1f} deg off the camera axis")
    print(f"steerable paper coverage {table['steerable_paper_cm2']:.2f} cm2 ({table['confirm']}); "
          f"{wall_s:.0f} s")
    print(f"wrote {target} (the old pose kept as comments); next: larynx-sim coverage --anatomy {target.parent}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "place", help="find an endoscope pose for an anatomy (entry point, axis, roll)",
        description="Search the endoscope's start: the tip face 10-40 mm above the glottis along the airway's "
                    "centerline, its axis within 30 deg of it, the scope clear of the tissue by --margin-mm, the "
                    "glottis in the camera's 85 deg cone and unoccluded; among those, the pose with the most "
                    "steerable paper-protocol coverage (cheap estimates, then full 10,000 x 1,000 runs of the best and "
                    "of the anatomy's own pose where that keeps the same rules, the larger winning). Writes "
                    "the pose into anatomy.toml, the old one kept as comments, with a [placement] table. The "
                    "centerline comes from anatomy.toml's [airway] (import-ct) or from the scored surface.")
    p.add_argument("--anatomy", required=True, metavar="A",
                   help="an anatomy folder (import-ct's, or one with only tissue_cropped.stl), or phantom-1/phantom-2")
    p.add_argument("--out", metavar="FILE",
                   help="write the anatomy.toml here (its meshes copied beside it) instead of over the anatomy's own")
    p.add_argument("--superior-axis", metavar="X,Y,Z",
                   help="toward the head, mesh frame, where no CT says it (default: against the existing pose's axis)")
    p.add_argument("--margin-mm", type=float, default=0.5, help="clearance of the scope from the tissue (default 0.5)")
    p.add_argument("--above-glottis-mm", default="10,40", metavar="MIN,MAX",
                   help="tip face height above the glottis along the centerline (default 10,40)")
    p.add_argument("--max-tilt-deg", type=float, default=30.0, help="axis from the centerline (default 30)")
    p.add_argument("--estimate-configs", type=int, default=1000,
                   help="configurations of each cheap estimate (default 1000, 100 rays)")
    p.add_argument("--seed", type=int, default=0, help="seed of the estimates and the confirming run (default 0)")
    p.add_argument("--workers", type=int, default=2, help="processes for the estimates (default 2)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(handler=cmd_place)
