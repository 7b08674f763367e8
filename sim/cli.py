"""The `larynx-sim` command line.

Each subcommand lives in a small handler. More subcommands live in sim/commands/, one
module each, found at start-up. `main` turns every failure into one line on stderr:

- bad input (a LarynxSimError, or a command line argparse refuses): exit code 2;
- larynx-sim's own failure (an InternalError: the physics diverged, a settle did not
  converge, offscreen rendering failed; or any unexpected exception): exit code 1, with
  what to send in a report; the traceback only with `--debug`;
- Ctrl-C: "interrupted", exit code 130.

Output flags are checked before anything is computed (models.atomic_files).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import importlib
import math
import os
import pkgutil
import sys
import traceback
import warnings

from larynx_sim.models.design import load_design
from larynx_sim.models.errors import LarynxSimError
from larynx_sim.sim import commands
from larynx_sim.sim.cli_options import (
    add_anatomy_options,
    add_calibration_option,
    add_design_option,
    add_fiber_option,
    add_output_folder_option,
    format_configuration,
    print_json,
    scene_description,
)

EXIT_INTERNAL, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 1, 2, 130
DEBUG_HELP = "on a failure, also print the Python traceback (for a bug report)"
# sim.bench.BENCHMARKS, not imported here so that parsing a command line loads no MuJoCo
BENCH_CHOICES = ("settle", "collision", "rays", "protocol", "strict", "table2", "render", "physics", "sweep",
                 "reach", "report")


MAX_KINEMATICS_STEPS = 10_000  # rows of the bend curve; with --compare-sim each is a settle (~0.5 ms)


def cmd_kinematics(args: argparse.Namespace) -> int:
    from larynx_sim.analysis.kinematics_report import format_kinematics_report, kinematics_report
    from larynx_sim.models.kinematics import SheathKinematics
    from larynx_sim.models.units import mm_to_m
    from larynx_sim.sim.machine import versions

    design = load_design(args.design)
    closure_mm = SheathKinematics(design.sheath).tendon_full_closure * 1e3
    smallest = closure_mm / MAX_KINEMATICS_STEPS
    if not (math.isfinite(args.step_mm) and smallest <= args.step_mm):
        raise LarynxSimError(f"--step-mm {args.step_mm:g} is not allowed: must be >= {smallest:.3g} mm (at most "
                             f"{MAX_KINEMATICS_STEPS} steps to the design's full closure at {closure_mm:.4g} mm)")
    simulator = None
    if args.compare_sim:
        from larynx_sim.sim.sheath_sim import SheathSimulator

        simulator = SheathSimulator(design)
    report = kinematics_report(design, step=mm_to_m(args.step_mm), simulator=simulator)
    if args.json:
        report["versions"] = versions()
        print_json(report)
    else:
        print(format_kinematics_report(report))
    return 0


def cmd_build(args: argparse.Namespace) -> int:
    from larynx_sim.models.atomic_files import check_output_folder
    from larynx_sim.models.scene import build_sheath_only_scene
    from larynx_sim.sim.scene_files import write_scene

    check_output_folder(args.out)
    if args.sheath_only:
        path = write_scene(build_sheath_only_scene(load_design(args.design)), args.out)
    else:
        from larynx_sim.sim.scene_builder import build

        built = build(scene_description(args, args.anatomy or "phantom-1", args.fiber, load_design(args.design)))
        origin = "reused from cache" if built.hulls.from_cache else "computed and cached"
        print(f"collision hulls: {len(built.hulls.hulls)} convex pieces, {origin} ({built.hulls.key[:12]})")
        print("start keyframe q: " + format_configuration(built.start_configuration))
        path = write_scene(built.spec, args.out)
    print(f"wrote {path}  (open with: python -m mujoco.viewer --mjcf {path})")
    return 0


def _duration(seconds: float) -> str:
    """A time in us below 0.1 s, else in s, right-aligned."""
    return f"{seconds * 1e6:9.1f} us" if seconds < 0.1 else f"{seconds:10.2f} s"


def cmd_bench(args: argparse.Namespace) -> int:
    from larynx_sim.sim.bench import BENCHMARKS, run_benchmarks
    from larynx_sim.sim.machine import machine_description, versions

    if args.repeats < 1:
        raise LarynxSimError(f"--repeats {args.repeats} is not allowed: must be >= 1")
    results = run_benchmarks(repeats=args.repeats, only=tuple(args.only or BENCHMARKS),
                             anatomy=args.anatomy or "phantom-1")
    machine = machine_description()
    if args.json:
        print_json({"machine": machine, "versions": versions(),
                     "results": [r.as_dict() for r in results]})
        return 0
    print(f"machine: {machine}")
    print(f"mujoco {versions()['mujoco']}")
    for r in results:
        print(f"{r.name:24s} median {_duration(r.median_s)}   p90 {_duration(r.p90_s)}   x{r.repeats}"
              f"{f'  (target <= {_duration(r.target_s).strip()})' if r.target_s is not None else ''}"
              f"\n{'':24s} {r.detail}")
    return 0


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

    from larynx_sim.models.design import LAB_DESIGN
    from larynx_sim.models.run_limits import STUDY_RUNS
    from larynx_sim.sim.coverage import LIMITS, CoverageJob, CoverageParams

    divergence = None if args.divergence_deg is None else math.radians(args.divergence_deg)
    params = CoverageParams(protocol=args.protocol, configs=args.configs, rays=args.rays, divergence=divergence,
                            laser_range=args.laser_range_mm * 1e-3, seed=args.seed, backend=args.ray_backend,
                            camera_check=args.camera_check, checkpoints=_parse_counts(args.checkpoints,
                                                                                      "--checkpoints"))
    if not 1 <= args.seeds <= LIMITS["seeds"]:
        raise LarynxSimError(f"--seeds {args.seeds} is not allowed: must be in [1, {LIMITS['seeds']}]")
    if args.seed + args.seeds > 2**32:
        raise LarynxSimError(f"--seed {args.seed} with --seeds {args.seeds} is not allowed: seeds must stay < 2^32")
    if args.workers is not None and not 1 <= args.workers <= 256:
        raise LarynxSimError(f"--workers {args.workers} is not allowed: must be in [1, 256]")
    # The paper protocol models the prototype as the lab did (models.design.LAB_DESIGN).
    design = load_design(args.design, base=LAB_DESIGN if params.protocol == "paper" else None)
    calibration = None
    if args.calibration:
        from larynx_sim.models.calibration import load_calibration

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
    from larynx_sim.models.atomic_files import check_output_folder
    from larynx_sim.sim.coverage_outputs import CoverageBatch, missing_pictures
    from larynx_sim.sim.output_folder import default_output

    out = check_output_folder(args.out or default_output())
    jobs, calibration = _coverage_jobs(args)
    workers = args.workers or min(len(jobs), os.cpu_count() or 1)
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


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser that refuses a command line in one line, with a pointer to
    --help, instead of the usage block (exit code 2)."""

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {_one_line(message)} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    from larynx_sim.models import __version__

    parser = OneLineParser(
        prog="larynx-sim",
        description="Simulator of a tendon-driven notched Nitinol sheath that steers a laser "
                    "fiber out of a flexible laryngoscope.")
    parser.add_argument("--version", action="version", version=f"larynx-sim {__version__}")
    parser.add_argument("--debug", action="store_true", help=DEBUG_HELP)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("kinematics", help="analytic bend curve of a design (Swaney model)",
                       description="Neutral axis, max bend, min bend radius and the bend curve "
                                   "of the sheath, from the Swaney et al. 2017 model.")
    add_design_option(p)
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument("--compare-sim", action="store_true",
                   help="settle the MuJoCo sheath at every step and add phi_sim_deg, tip_error_mm")
    p.add_argument("--step-mm", type=float, default=0.1, help="tendon displacement step [mm] (default 0.1)")
    p.set_defaults(handler=cmd_kinematics)

    p = sub.add_parser("build", help="write a MuJoCo scene.xml",
                       description="Write DIR/scene.xml and DIR/assets/; it reloads with "
                                   "mujoco.MjModel.from_xml_path and opens in python -m mujoco.viewer.")
    p.add_argument("--sheath-only", action="store_true", help="the sheath alone on a plain background")
    add_fiber_option(p)
    add_output_folder_option(p)
    add_anatomy_options(p)
    add_design_option(p)
    p.set_defaults(handler=cmd_build)

    p = sub.add_parser("bench", help="time the hot paths on this machine",
                       description="Benchmarks, each printed with the machine's CPU model.")
    p.add_argument("--repeats", type=int, default=200,
                   help="runs per figure (default 200; collision queries run 10x as many)")
    p.add_argument("--only", action="append",
                   choices=BENCH_CHOICES,
                   help="run only this benchmark (repeatable; default all): protocol = one paper-protocol run, "
                        "strict = one strict run, table2 = Table II's six runs on larynx2_c2 (2 workers), "
                        "physics = instrument-tissue contact depth over 2,000 random targets, sweep = design-study "
                        "jobs per minute on the process pool and on Dask, reach = `reach` for three instruments "
                        "on larynx3_c1 (or --anatomy), report = size of the main job's report.html and its "
                        "opening time in headless Chromium")
    p.add_argument("--anatomy", metavar="ID_OR_PATH",
                   help="anatomy of every figure but the settle (default phantom-1; "
                        "a scan folder, e.g. ../shared/data/larynx/larynx3_c1, for real-anatomy figures)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=cmd_bench)

    p = sub.add_parser("coverage", help="reachable and visible tissue, traditional vs steerable fiber",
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
    p.add_argument("--configs", type=int, default=10_000,
                   help="accepted configurations per run (default 10000, at most 1000000)")
    p.add_argument("--rays", type=int, default=1_000,
                   help="laser rays per configuration, and camera rays in the paper's camera pass (default 1000)")
    p.add_argument("--seeds", type=int, default=1,
                   help="runs per anatomy and fiber, seeds --seed .. --seed + N - 1 (default 1); the table shows "
                        "mean +- standard deviation")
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

    for module in sorted(m.name for m in pkgutil.iter_modules(commands.__path__)):
        importlib.import_module(f"larynx_sim.sim.commands.{module}").register(sub)
    for subparser in sub.choices.values():  # --debug after the command too
        subparser.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=DEBUG_HELP)
    return parser


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


def _bad_gl_variable(exc: Exception) -> bool:
    """Whether `exc` is mujoco refusing the user's MUJOCO_GL at its import (bad input)."""
    return isinstance(exc, RuntimeError) and str(exc).startswith("invalid value for environment variable MUJOCO_GL")


def _versions_line() -> str:
    """larynx-sim, mujoco and python versions, without importing mujoco."""
    from importlib.metadata import PackageNotFoundError, version
    import platform

    from larynx_sim.models import __version__

    try:
        mujoco_version = version("mujoco")
    except PackageNotFoundError:
        mujoco_version = "not installed"
    return f"larynx-sim {__version__}, mujoco {mujoco_version}, python {platform.python_version()}"


def internal_error_line(command: str, exc: BaseException, debug: bool = False) -> str:
    """The one line of larynx-sim's own failure: what failed, and what to report."""
    return (f"larynx-sim {command}: internal error: {type(exc).__name__}: {_one_line(exc)} -- this is a failure "
            f"of larynx-sim, not of your input: please report it with the full command line and these versions: "
            f"{_versions_line()}" + ("" if debug else " (add --debug for the traceback)"))


def _run(args: argparse.Namespace) -> int:
    """The handler's exit code, every failure one line on stderr (see the module doc)."""
    command = args.command
    try:
        return args.handler(args)
    except KeyboardInterrupt:
        if args.debug:
            traceback.print_exc()
        print(f"larynx-sim {command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # the reader (e.g. `| head`) left: stop quietly, as Unix tools do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_INTERNAL
    except Exception as exc:
        if args.debug:
            traceback.print_exc()
        if isinstance(exc, LarynxSimError):
            print(f"larynx-sim {command}: error: {_one_line(exc)}", file=sys.stderr)
            return EXIT_BAD_INPUT
        if _bad_gl_variable(exc):
            print(f"larynx-sim {command}: error: {_one_line(exc)} (set MUJOCO_GL to egl, osmesa or glfw, "
                  f"or leave it unset)", file=sys.stderr)
            return EXIT_BAD_INPUT
        print(internal_error_line(command, exc, args.debug), file=sys.stderr)
        return EXIT_INTERNAL


_default_showwarning = warnings.showwarning


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Warnings of larynx-sim (a DesignWarning) as one line on stderr; others as Python shows them."""
    from larynx_sim.models.design_checks import DesignWarning

    if issubclass(category, DesignWarning):
        print(f"larynx-sim: warning: {_one_line(message)}", file=sys.stderr if file is None else file)
    else:
        _default_showwarning(message, category, filename, lineno, file, line)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `larynx-sim`; returns the exit code (argparse exits itself for
    --help, --version and a command line it refuses)."""
    # Offscreen rendering needs the GL backend chosen before mujoco is first imported;
    # here, not at import, so that importing this module leaves the environment alone.
    os.environ.setdefault("MUJOCO_GL", "egl")
    warnings.showwarning = _show_warning
    try:
        args = build_parser().parse_args(argv)
    except KeyboardInterrupt:
        print("larynx-sim: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    return _run(args)


if __name__ == "__main__":
    sys.exit(main())
