"""`larynx-sim bench`: time the hot paths (sim.bench), each figure printed with the machine."""

from __future__ import annotations

import argparse

from larynx_sim.models.errors import LarynxSimError
from larynx_sim.sim.cli.options import print_json

# sim.bench.suite.BENCHMARKS, not imported here so that parsing a command line loads no MuJoCo
MAX_REPEATS = 10_000  # runs per figure: 100,000 collision queries, a few minutes of settles at most
BENCH_CHOICES = ("settle", "collision", "rays", "protocol", "strict", "table2", "render", "physics", "sweep",
                 "reach", "report", "convergence", "rays_per_config", "import_ct", "place")


def _duration(seconds: float) -> str:
    """A time in us below 0.1 s, else in s, right-aligned."""
    return f"{seconds * 1e6:9.1f} us" if seconds < 0.1 else f"{seconds:10.2f} s"


def cmd_bench(args: argparse.Namespace) -> int:
    from larynx_sim.models.files.provenance import machine_description, versions
    from larynx_sim.sim.bench.suite import BENCHMARKS, run_benchmarks

    if not 1 <= args.repeats <= MAX_REPEATS:
        raise LarynxSimError(f"--repeats {args.repeats} is not allowed: must be in [1, {MAX_REPEATS}] (collision "
                             "queries run 10x as many)")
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


def register(subparsers) -> None:
    p = subparsers.add_parser("bench", help="time the hot paths on this machine",
                       description="Benchmarks, each printed with the machine's CPU model.")
    p.add_argument("--repeats", type=int, default=200,
                   help=f"runs per figure (default 200, at most {MAX_REPEATS}; collision queries run 10x as many)")
    p.add_argument("--only", action="append",
                   choices=BENCH_CHOICES,
                   help="run only this benchmark (repeatable; default all): protocol = one paper-protocol run, "
                        "strict = one strict run, table2 = Table II's six runs on larynx2_c2 (2 workers), "
                        "physics = instrument-tissue contact depth over 2,000 random targets, sweep = design-study "
                        "jobs per minute on the process pool and on Dask, reach = `reach` for three instruments "
                        "on larynx3_c1 (or --anatomy), report = size of the main job's report.html and its "
                        "opening time in headless Chromium, convergence = the estimate at 10000 configurations "
                        "against the run of 80000 (larynx2_c2 and phantom-1, both fibers; minutes), "
                        "rays_per_config = 1000 against 4000 rays per configuration on larynx2_c2, "
                        "import_ct = `import-ct` on the shared CT (target 60 s), "
                        "place = `place` on its output or on --anatomy FOLDER (target 5 min)")
    p.add_argument("--anatomy", metavar="ID_OR_PATH",
                   help="anatomy of every figure but the settle (default phantom-1; "
                        "a scan folder, e.g. ../shared/data/larynx/larynx3_c1, for real-anatomy figures)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=cmd_bench)
