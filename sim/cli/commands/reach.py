"""`larynx-sim reach`: which instrument reaches this lesion, and how (sim.planning.reach).

    larynx-sim reach --target-mm 7.6,0.1,1.3 --radius-mm 1 --out plan/      # phantom-1
    larynx-sim reach --anatomy scan/ --region ventricles --instrument steerable --json

Prints a table (instrument, reachable, fractions, score terms, joint values, motor
turns); --json prints the document instead; --out DIR writes reach.json and, per
reachable instrument, <instrument>.png: the endoscope's view at the best
configuration, the aiming spot on the target. The folder is staged and replaces an
earlier output whole (models.files.atomic_files).
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from larynx_sim.models.errors import ParameterError
from larynx_sim.sim.cli.options import (
    add_anatomy_options,
    add_design_option,
    format_configuration,
    instrument_argument,
    print_json,
    scene_description,
)

STILL_SIZE = (640, 480)  # [px]
JSON_NAME = "reach.json"
NOT_REACHABLE = "not reachable: no configuration to show"


def register(subparsers) -> None:
    """Add the `reach` subcommand."""
    from larynx_sim.models.endoscope.instrument_choice import INSTRUMENT_HELP
    from larynx_sim.models.planning.reach_params import (
        CLEARANCE_CAP,
        DEFAULT_INSTRUMENTS,
        LIMITS,
        MAX_RADIUS,
        ON_SURFACE_TOLERANCE,
        WEIGHTS,
        ReachParams,
    )

    weights = ", ".join(f"{name} {w:g}" for name, w in WEIGHTS.items())
    p = subparsers.add_parser(
        "reach", help="can each instrument lase this target while the camera sees the spot, and how",
        description="Target planning on one anatomy: for each instrument, whether the target can be lased while "
                    "the endoscope camera of the same configuration sees the spot (the strict coverage rule), "
                    "the fraction of the target's area that can, and the best configuration with its joint "
                    "values and the actuation unit's motor turns. Search: the coverage sampler's configurations, "
                    "focused draws around those aiming nearest, then Nelder-Mead. Best = highest score, "
                    f"weights {weights}: clearance from the tissue (saturating at {CLEARANCE_CAP * 1e3:g} mm), "
                    "cos of the beam's angle to the surface normal, spot nearness to the image centre. "
                    "Same seed, same answer.")
    add_anatomy_options(p)
    target = p.add_mutually_exclusive_group(required=True)
    target.add_argument("--target-mm", metavar="X,Y,Z",
                        help="target centre on the scored surface, mesh frame [mm] (within "
                             f"{ON_SURFACE_TOLERANCE * 1e3:g} mm of it); with --radius-mm; a negative first "
                             "coordinate needs the = form, --target-mm=-42,-35,-50")
    target.add_argument("--region", metavar="NAME",
                        help="a named region of the anatomy (the phantoms': supraglottis, false_folds, ventricles, "
                             "vocal_folds_superior, vocal_folds_inferior, subglottis)")
    target.add_argument("--faces", metavar="FILE",
                        help="a face selection: CSV with a 'face' column (0-based indices of the scored surface's "
                             "faces), or a PLY/STL/OBJ mesh of the selected faces in mm (matched by centroid)")
    p.add_argument("--radius-mm", type=float,
                   help=f"target radius around --target-mm [mm], in (0, {MAX_RADIUS * 1e3:g}]")
    p.add_argument("--instrument", action="append", type=instrument_argument, metavar="NAME",
                   help=f"{INSTRUMENT_HELP} (repeatable; default {', '.join(DEFAULT_INSTRUMENTS)})")
    low, high = LIMITS["configs"]
    p.add_argument("--configs", type=int, default=ReachParams.configs,
                   help=f"configurations sampled per instrument body (default {ReachParams.configs}, "
                        f"{low}-{high}); the focused draws around the nearest add about as many candidates")
    low, high = LIMITS["rays"]
    p.add_argument("--rays", type=int, default=ReachParams.rays,
                   help=f"beam rays per configuration for the fraction (default {ReachParams.rays}, {low}-{high})")
    low, high = LIMITS["starts"]
    p.add_argument("--refine-starts", type=int, default=ReachParams.starts,
                   help=f"Nelder-Mead starts (default {ReachParams.starts}, {low}-{high})")
    low, high = LIMITS["evaluations"]
    p.add_argument("--refine-evaluations", type=int, default=ReachParams.evaluations,
                   help=f"objective evaluations per start (default {ReachParams.evaluations}, {low}-{high})")
    p.add_argument("--laser-range-mm", type=float, default=ReachParams.laser_range * 1e3,
                   help="laser range [mm] (default 3)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--out", metavar="DIR",
                   help=f"write {JSON_NAME} and one endoscope still per reachable instrument here (a new or empty "
                        "folder, or an earlier reach output, which is replaced)")
    p.add_argument("--json", action="store_true", help="print the JSON document instead of the table")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_design_option(p)
    p.set_defaults(handler=cmd_reach)


def _params(args: argparse.Namespace):
    from larynx_sim.models.planning.reach_params import ReachParams

    if not math.isfinite(args.laser_range_mm):
        raise ParameterError(f"--laser-range-mm {args.laser_range_mm:g} is not allowed: must be in (0, 100]")
    return ReachParams(configs=args.configs, rays=args.rays, seed=args.seed, laser_range=args.laser_range_mm * 1e-3,
                       starts=args.refine_starts, evaluations=args.refine_evaluations)


def _target(args: argparse.Namespace, anatomy):
    from larynx_sim.models.anatomy.loader import parse_triplet_mm
    from larynx_sim.models.planning.reach_target import target_from_file, target_from_point, target_from_region

    if args.target_mm is not None:
        if args.radius_mm is None:
            raise ParameterError("--target-mm needs --radius-mm R (the target's radius [mm])")
        return target_from_point(anatomy.scored, parse_triplet_mm(args.target_mm, "--target-mm"), args.radius_mm)
    if args.radius_mm is not None:
        raise ParameterError("--radius-mm goes with --target-mm only")
    if args.region is not None:
        return target_from_region(anatomy, args.region)
    return target_from_file(anatomy.scored, args.faces)


def cmd_reach(args: argparse.Namespace) -> int:
    from larynx_sim.models.files.atomic_files import check_output_folder
    from larynx_sim.models.sheath.design_file import load_design
    from larynx_sim.sim.planning.reach import DEFAULT_INSTRUMENTS, plan_reach
    from larynx_sim.sim.planning.reach_record import reach_document
    from larynx_sim.sim.scene.builder import load_scene_anatomy

    out = check_output_folder(args.out) if args.out else None
    params = _params(args)
    instruments = args.instrument or list(DEFAULT_INSTRUMENTS)
    description = scene_description(args, args.anatomy or "phantom-1", "steerable", load_design(args.design))
    anatomy = load_scene_anatomy(description)
    target = _target(args, anatomy)
    bar = None
    if not args.quiet and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=None, desc="reach", unit="stage", file=sys.stderr)
    try:
        plan = plan_reach(description, target, instruments, params,
                          progress=(lambda text: (bar.set_description(text), bar.update(1))) if bar else None)
    finally:
        if bar:
            bar.close()
    document = reach_document(plan, anatomy, params, description.design)
    if out is not None:
        _write_folder(out, plan, document, params)
    if args.json:
        print_json(document)
        return 0
    print(format_summary(plan, document))
    if out is not None:
        made = [name for name, entry in document["stills"].items() if entry["written"]]
        print(f"\nwrote {out}/ ({JSON_NAME}{''.join(', ' + name for name in made)})")
        missing = [(name, entry["reason"]) for name, entry in document["stills"].items()
                   if not entry["written"] and entry["reason"] != NOT_REACHABLE]
        if missing:
            print(f"larynx-sim reach: warning: no still {', '.join(n for n, _ in missing)}: {missing[0][1]}",
                  file=sys.stderr)
    return 0


def render_still(plan, result, params) -> np.ndarray:
    """(480, 640, 3) uint8: the endoscope's view at the best configuration, the beam and
    its aiming spot drawn (sim.render.scene_renderer)."""
    from larynx_sim.sim.render.scene_renderer import SceneRenderer

    body = plan.bodies[result.instrument.body]
    built = body.built
    data = built.new_data()
    built.configurator.apply(data, result.best.q)
    cone = built.description.design.beam_cone(result.instrument.name)
    with SceneRenderer(built, *STILL_SIZE, camera="endoscope", laser_range=params.laser_range, divergence=cone,
                       beam_axis=result.instrument.beam_axis) as renderer:
        return renderer.render(data)


def _write_folder(out, plan, document: dict, params) -> None:
    """Write the stills and reach.json into the staged folder `out`; the document gains
    `stills`: per file, written or the reason not."""
    from larynx_sim.models.errors import RenderError
    from larynx_sim.models.files.atomic_files import atomic_write_text, staged_folder
    from larynx_sim.sim.render.video import write_still

    stills = {}
    with staged_folder(out) as staging:
        for result in plan.results:
            name = f"{result.instrument.slug}.png"
            if result.best is None:
                stills[name] = {"written": False, "reason": NOT_REACHABLE}
                continue
            try:
                write_still(staging / name, render_still(plan, result, params))
                stills[name] = {"written": True}
            except RenderError as exc:  # no offscreen GL here: recorded, the rest written
                stills[name] = {"written": False, "reason": " ".join(str(exc).split())}
        document["stills"] = stills
        atomic_write_text(staging / JSON_NAME, json.dumps(document, indent=2) + "\n")


def format_summary(plan, document: dict) -> str:
    """The human table: one block per instrument."""
    target = document["target"]
    where = {"point": lambda t: f"point {t['surface_point_mm']} mm, radius {t['radius_mm']:g} mm",
             "region": lambda t: f"region {t['region']}", "faces": lambda t: f"faces of {t['file']}"}[target["kind"]]
    lines = [f"reach on {document['anatomy']}: target {where(target)} ({target['faces']} faces, "
             f"{target['area_mm2']:.2f} mm^2); lased while the same configuration's camera sees the spot",
             "",
             f"{'instrument':<14}{'reachable':<11}{'seen':>7}{'lased':>7}{'score':>8}{'clear mm':>10}"
             f"{'beam deg':>10}{'off-ctr deg':>13}"]
    for result, record in zip(plan.results, document["instruments"]):
        best = record["best"]
        terms = (f"{best['score']:>8.3f}{best['clearance_mm']:>10.2f}{best['beam_angle_deg']:>10.1f}"
                 f"{best['spot_off_centre_deg']:>13.1f}") if best else f"{'-':>8}{'-':>10}{'-':>10}{'-':>13}"
        lines.append(f"{record['instrument']:<14}{'yes' if record['reachable'] else 'no':<11}"
                     f"{record['fraction_seen']:>7.0%}{record['fraction_lased']:>7.0%}{terms}")
    for result, record in zip(plan.results, document["instruments"]):
        if record["best"] is None:
            continue
        turns = record["best"]["motor_turns"]
        lines += ["", f"{record['instrument']} best configuration: {format_configuration(result.best.q)}",
                  f"  motor turns: translation {turns['translation']:.3f}, rotation {turns['rotation']:.3f}, "
                  f"bending {turns['bending']:.3f}"
                  + ("" if turns["within_travel"] else f"  (carriage {turns['carriage_advance_mm']:.2f} mm: beyond "
                     f"its {turns['travel_mm']:g} mm travel)")]
    lines += ["", "reachable: the aiming spot (beam axis) can be put on the target while the camera sees it; "
              "seen: fraction of the target's area inside some configuration's beam cone while seen (a cone's "
              "edge may graze a target its axis cannot aim at); lased: inside a beam cone at all; score weights "
              + ", ".join(f"{k} {v:g}" for k, v in document["score"]["weights"].items())]
    return "\n".join(lines)
