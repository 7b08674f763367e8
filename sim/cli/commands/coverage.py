"""`larynx-sim coverage`: the main job, reachable and visible tissue per anatomy and fiber
(sim.coverage), its table and its output folder."""

from __future__ import annotations

import argparse
import os
import sys

from larynx_sim.models.errors import LarynxSimError
from larynx_sim.sim.cli.options import (
    add_anatomy_options,
    add_calibration_option,
    add_design_option,
    add_fiber_option,
    add_output_folder_option,
    announce_cost,
    coverage_seconds,
    print_json,
    scene_description,
)

CONVERGE_CAP = 640_000  # --until-converged's default cap: 5000 doubled 7 times


def _parse_counts(text: str | None, flag: str) -> tuple[int, ...]:
    if not text:
        return ()
    try:
        return tuple(int(part) for part in text.split(","))
    except ValueError:
        raise LarynxSimError(f"{flag} {text!r} is not allowed: must be integers separated by commas") from None


def _coverage_jobs(args: argparse.Namespace):
    """The jobs of a coverage command line and its calibration parameters (or None)."""
    import dataclasses
    import math

    from larynx_sim.models.run_limits import STUDY_RUNS, check_workers
    from larynx_sim.models.sheath.design import LAB_DESIGN
    from larynx_sim.models.sheath.design_file import load_design
    from larynx_sim.sim.coverage.run import LIMITS, CoverageJob, CoverageParams

    divergence = None if args.divergence_deg is None else math.radians(args.divergence_deg)
    configs = args.configs if args.configs is not None else (
        CONVERGE_CAP if args.until_converged is not None else 10_000)
    params = CoverageParams(protocol=args.protocol, configs=configs, rays=args.rays, divergence=divergence,
                            laser_range=args.laser_range_mm * 1e-3, seed=args.seed, backend=args.ray_backend,
                            camera_check=args.camera_check, checkpoints=_parse_counts(args.checkpoints,
                                                                                      "--checkpoints"),
                            until_converged_pct=args.until_converged)
    if not 1 <= args.seeds <= LIMITS["seeds"]:
        raise LarynxSimError(f"--seeds {args.seeds} is not allowed: must be in [1, {LIMITS['seeds']}]")
    if args.seed + args.seeds > 2**32:
        raise LarynxSimError(f"--seed {args.seed} with --seeds {args.seeds} is not allowed: seeds must stay < 2^32")
    if args.workers is not None:
        check_workers(args.workers)
    # The paper protocol models the prototype as the lab did (models.sheath.design.LAB_DESIGN).
    design = load_design(args.design, base=LAB_DESIGN if params.protocol == "paper" else None)
    calibration = None
    if args.calibration:
        from larynx_sim.models.sheath.calibration import load_calibration

        loaded = load_calibration(args.calibration)
        design = loaded.apply(design)  # its pre-curvature; the gain only rescales the tendon axis
        calibration = {"file": str(args.calibration), "slope_deg_per_mm": math.degrees(loaded.slope) * 1e-3,
                       "intercept_deg": math.degrees(loaded.intercept)}
    seeds = range(args.seed, args.seed + args.seeds)
    anatomies, fibers = args.anatomy or ["phantom-1", "phantom-2"], args.fiber or ["traditional", "steerable"]
    for flag, values in (("--anatomy", anatomies), ("--fiber", fibers)):  # fibers are canonical names here
        twice = next((v for v in values if values.count(v) > 1), None)
        if twice is not None:
            raise LarynxSimError(f"{flag} {twice} is given twice: each run needs its own anatomy and fiber")
    runs = len(anatomies) * len(fibers) * args.seeds
    if runs > STUDY_RUNS:
        raise LarynxSimError(f"{len(anatomies)} anatomies x {len(fibers)} fibers x {args.seeds} seeds = {runs} runs "
                             f"is not allowed: at most {STUDY_RUNS} runs in one coverage batch")
    jobs = [CoverageJob(scene_description(args, a, f, design), dataclasses.replace(params, seed=seed))
            for a in anatomies for f in fibers for seed in seeds]
    return jobs, calibration


def cmd_coverage(args: argparse.Namespace) -> int:
    from larynx_sim.analysis.coverage_report import MEASURES, coverage_table
    from larynx_sim.models.files.atomic_files import check_output_folder
    from larynx_sim.sim.cli.options import default_output
    from larynx_sim.sim.coverage.outputs import CoverageBatch, missing_pictures

    out = check_output_folder(args.out or default_output())
    jobs, calibration = _coverage_jobs(args)
    workers = args.workers or min(len(jobs), os.cpu_count() or 1)
    configs = jobs[0].params.configs  # --configs, else its default (10,000, or the cap of --until-converged)
    announce_cost("coverage", coverage_seconds(len(jobs), configs, args.rays, workers),
                  f"{len(jobs)} runs of {configs} configurations x {args.rays} rays on {workers} worker(s)")
    bar = None
    if not args.quiet and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(jobs), desc="coverage runs", unit="run", file=sys.stderr)
    try:
        batch = CoverageBatch.run(jobs, workers=workers, on_done=(lambda run: bar.update(1)) if bar else None,
                                  extra_parameters={"calibration": calibration} if calibration else None)
    finally:
        if bar:
            bar.close()
    document = batch.write(out, report=not args.no_report)
    missing = missing_pictures(document["pictures"])
    if missing:
        print(f"larynx-sim coverage: warning: {missing} (recorded in coverage.json; the rest is written)",
              file=sys.stderr)
    if args.json:
        print_json(document)
    else:
        print(coverage_table(batch.summary))
        print(f"\nwrote {out}/ (coverage.json, coverage.csv, summary.csv, one .ply and .png per run"
              f"{'' if args.no_report else ', report.html: open it in a browser'}; "
              f"every run also reports {', '.join(m for m in MEASURES if m != batch.parameters['protocol'])} areas)")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("coverage", help="reachable and visible tissue, traditional vs steerable fiber",
                       description="Coverage of the laser: sampled valid configurations, a laser cone from each "
                                   "fiber tip, the tissue reached within range that the endoscope camera also "
                                   "sees. Protocols: 'paper' (the lab framework's, which produced the paper's "
                                   "Table II: a camera pass over the reached faces) and 'strict' (the camera of "
                                   "each configuration must see the spot it lases). Every run reports the "
                                   "laser-reached, paper and strict areas. Default: both fibers on both phantoms.")
    add_anatomy_options(p, repeatable=True)
    add_fiber_option(p, repeatable=True)
    p.add_argument("--protocol", choices=["paper", "strict"], default="paper",
                   help="sampler and headline area (default paper: comparable with the published numbers)")
    p.add_argument("--configs", type=int, default=None,
                   help="accepted configurations per run (default 10000, at most 1000000); with --until-converged, "
                        f"the cap (default {CONVERGE_CAP})")
    p.add_argument("--until-converged", type=float, metavar="PCT", default=None,
                   help="grow each run by doublings from 5000 configurations until the estimated area not yet found "
                        "and the last doubling's gain are both under PCT %% (in [0.1, 50]), or the cap is reached; "
                        "the result is a run of that many configurations, and the JSON says why it stopped")
    p.add_argument("--rays", type=int, default=1_000,
                   help="laser rays per configuration, and camera rays in the paper's camera pass (default 1000)")
    p.add_argument("--seeds", type=int, default=1,
                   help="runs per anatomy and fiber, seeds --seed .. --seed + N - 1 (default 1); the table shows "
                        "mean +- standard deviation and the summary its 95 %% t-interval")
    p.add_argument("--checkpoints", metavar="N,N,...",
                   help="also report the areas of the first N configurations of each run (convergence)")
    p.add_argument("--divergence-deg", type=float, default=None,
                   help="full beam divergence [deg] for every fiber (default: each fiber's own, from the design: "
                        "2 asin(NA) = 60 for the sheath's FP200ERT, 40 for the clinical fiber)")
    p.add_argument("--laser-range-mm", type=float, default=3.0, help="laser range [mm] (default 3)")
    p.add_argument("--seed", type=int, default=0, help="first random seed (default 0)")
    p.add_argument("--ray-backend", choices=["embree", "mujoco"], default="embree",
                   help="ray engine of the laser and camera passes (default embree; mujoco: mj_multiRay, slower)")
    p.add_argument("--camera-check", choices=["rays", "render"], default="rays",
                   help="the strict protocol's test of whether a lased spot is seen: occlusion rays (default), "
                        "or an offscreen depth render of the endoscope camera (slower, for validation)")
    p.add_argument("--workers", type=int, help="processes (default: one per run, at most one per core)")
    add_output_folder_option(p, default="results/<timestamp>/")
    p.add_argument("--json", action="store_true", help="print the JSON document instead of the table")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--no-report", action="store_true",
                   help="do not write DIR/report.html, the design-review page (`larynx-sim report DIR` writes it)")
    add_design_option(p)
    add_calibration_option(p)
    p.set_defaults(handler=cmd_coverage)
