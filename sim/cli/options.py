"""Options and helpers shared by the subcommands of `larynx-sim`."""

from __future__ import annotations

import argparse
import datetime
import json
from pathlib import Path


def add_design_option(parser: argparse.ArgumentParser) -> None:
    """Add `--design FILE`; load it with models.sheath.design_file.load_design(args.design)."""
    parser.add_argument("--design", metavar="FILE",
                        help="sheath and fiber design, TOML in mm/deg (default: the paper's prototype)")


def instrument_argument(text: str) -> str:
    """argparse `type=` of --fiber: the canonical instrument name ("steerable",
    "traditional", "angled:30"); a bad one is refused in one line (exit 2)."""
    from larynx_sim.models.endoscope.instrument_choice import parse_instrument
    from larynx_sim.models.errors import ParameterError

    try:
        return parse_instrument(text).name
    except ParameterError as error:
        raise argparse.ArgumentTypeError(str(error).removeprefix("--fiber ")) from None


def add_fiber_option(parser: argparse.ArgumentParser, repeatable: bool = False,
                     default: str | None = "steerable", help_default: str | None = None) -> None:
    """Add `--fiber` (models.endoscope.instrument_choice): one instrument, or repeatable.
    `help_default`: the default the help names where the command fills it in later
    (`default` None, so that a given --fiber can be told from none)."""
    from larynx_sim.models.endoscope.instrument_choice import INSTRUMENT_HELP

    if repeatable:
        parser.add_argument("--fiber", action="append", type=instrument_argument, metavar="FIBER",
                            help=f"instrument to run: {INSTRUMENT_HELP} (repeatable; default traditional "
                                 "and steerable)")
    else:
        parser.add_argument("--fiber", type=instrument_argument, default=default, metavar="FIBER",
                            help=f"instrument in the working channel: {INSTRUMENT_HELP} "
                                 f"(default {help_default or default})")


def print_json(document: dict) -> None:
    """Print one JSON document on stdout, indented, keys in insertion order."""
    print(json.dumps(document, indent=2, sort_keys=False))


def add_output_folder_option(parser: argparse.ArgumentParser, default: str | None = None) -> None:
    """Add `--out DIR` (required without a `default`, which is text for the help); check
    it with models.files.atomic_files.check_output_folder before computing."""
    from larynx_sim.models.files.atomic_files import OUTPUT_FOLDER_RULE

    parser.add_argument("--out", metavar="DIR", required=default is None,
                        help=f"output folder{f' (default {default})' if default else ''}; {OUTPUT_FOLDER_RULE}")


def add_calibration_option(parser: argparse.ArgumentParser) -> None:
    """Add `--calibration FILE`; load it with models.sheath.calibration.load_calibration."""
    parser.add_argument("--calibration", metavar="FILE",
                        help="measured tendon-to-angle calibration TOML (from `larynx-sim calibrate`); "
                             "replaces the nominal map, pre-curvature included")


def add_anatomy_options(parser: argparse.ArgumentParser, repeatable: bool = False) -> None:
    """Add --anatomy, --units, --entry-mm, --toward-mm (see scene_description)."""
    parser.add_argument("--anatomy", metavar="ID_OR_PATH", action="append" if repeatable else "store",
                        help="built-in phantom (phantom-1, phantom-2), a folder with anatomy.toml and "
                             "tissue.stl, or a mesh file (STL/OBJ/PLY) with --entry-mm and --toward-mm")
    parser.add_argument("--units", choices=["mm", "m"], help="units of the mesh (default: anatomy.toml, else mm)")
    parser.add_argument("--entry-mm", metavar="X,Y,Z", help="endoscope tip position at zero advance, mesh frame [mm]")
    parser.add_argument("--toward-mm", metavar="X,Y,Z", help="a point the endoscope looks toward [mm]")


def scene_description(args: argparse.Namespace, anatomy: str, instrument: str, design):
    """The SceneDescription the anatomy flags of `args` ask for, with a loaded design."""
    from larynx_sim.models.anatomy.loader import parse_triplet_mm
    from larynx_sim.sim.scene.builder import SceneDescription

    return SceneDescription(
        anatomy=anatomy, instrument=instrument, units=args.units,
        entry_mm=parse_triplet_mm(args.entry_mm, "--entry-mm") if args.entry_mm else None,
        toward_mm=parse_triplet_mm(args.toward_mm, "--toward-mm") if args.toward_mm else None,
        design=design)


def format_configuration(q) -> str:
    """q in edge units, e.g. `endoscope_curvature=0 1/m, ..., fiber_advance=-13 mm`."""
    from larynx_sim.sim.scene.configuration import format_q

    return format_q(q)


def add_executor_options(parser: argparse.ArgumentParser) -> None:
    """Add `--scheduler ADDRESS` and `--workers N` (sim.studies.sweep.open_executor); check them
    with `check_executor_options`."""
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run on the Dask cluster of this scheduler (tcp://host:port); its workers need "
                             "larynx-sim and, to skip the hull computation, the same cache folder")
    parser.add_argument("--workers", type=int, help="local worker processes (default 2; 1 runs in this process)")


def check_executor_options(args: argparse.Namespace) -> None:
    """ParameterError for --workers outside [1, MAX_WORKERS] (models.run_limits) or given with --scheduler."""
    from larynx_sim.models.errors import ParameterError
    from larynx_sim.models.run_limits import check_workers

    if args.workers is not None:
        check_workers(args.workers)
    if args.workers is not None and args.scheduler is not None:
        raise ParameterError("--workers and --scheduler exclude each other: the cluster's workers run the jobs")


def default_output(kind: str | None = None) -> Path:
    """results/<kind>-<YYYYmmdd-HHMMSS>/ under the working folder (results/<YYYYmmdd-HHMMSS>/
    without a kind); writing it is models.files.atomic_files.staged_folder's."""
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("results") / (f"{kind}-{stamp}" if kind else stamp)


ANNOUNCE_ABOVE_S = 20.0  # a run estimated to take longer says so before it starts


def announce_cost(command: str, seconds: float, what: str) -> None:
    """Say on stderr, before the work starts, what a long run will cost (`what`, e.g.
    "20000 poses x 1000 rays") and about how long it takes here, where that is over
    ANNOUNCE_ABOVE_S; quiet for short runs."""
    import sys

    if seconds > ANNOUNCE_ABOVE_S:
        shown = f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.0f} min"
        print(f"larynx-sim {command}: {what}: about {shown} on this machine", file=sys.stderr, flush=True)


# A coverage run's cost here (README "Speed": Intel Xeon, 2 cores; the shared scans take
# up to twice as long): the scene, the sampler per configuration, the laser and camera
# passes per configuration x ray. First runs on an anatomy add its hulls (30-90 s, once).
RUN_SCENE_S, RUN_CONFIG_S, RUN_RAY_S = 1.0, 0.7e-3, 0.5e-6


def coverage_seconds(runs: int, configs: int, rays: int, workers: int) -> float:
    """About how long `runs` coverage runs of configs x rays take on `workers` processes [s]."""
    per_run = RUN_SCENE_S + configs * RUN_CONFIG_S + configs * rays * RUN_RAY_S
    return per_run * -(-runs // max(1, workers))
