"""`larynx-sim optimize`: search a study's [search] ranges for the best sheath (sim.studies.optimize)."""

from __future__ import annotations

import argparse
import sys

from larynx_sim.analysis.seed_statistics import verdict
from larynx_sim.sim.cli.options import (
    add_executor_options,
    add_output_folder_option,
    check_executor_options,
    print_json,
)


def _line(index: int, evaluation) -> str:
    values = ", ".join(f"{k.split('.')[-1]}={v:.4g}" for k, v in evaluation.values.items()) or "base design"
    if evaluation.reasons:
        return f"trial {index:3d}  {values}: infeasible ({evaluation.reasons[0]})"
    return f"trial {index:3d}  {values}: {evaluation.mean:.3f} +- {evaluation.seed_std:.3f} cm2"


def cmd_optimize(args: argparse.Namespace) -> int:
    from larynx_sim.models.errors import ParameterError
    from larynx_sim.models.files.atomic_files import check_output_folder
    from larynx_sim.models.files.provenance import versions
    from larynx_sim.models.run_limits import SEED_END
    from larynx_sim.models.study import load_study
    from larynx_sim.sim.cli.options import default_output
    from larynx_sim.sim.studies.optimize import MAX_TRIALS, optimize, write_result

    if not 1 <= args.trials <= MAX_TRIALS:
        raise ParameterError(f"--trials {args.trials} is not allowed: must be in [1, {MAX_TRIALS}]")
    check_executor_options(args)
    if not 0 <= args.seed < SEED_END:
        raise ParameterError(f"--seed {args.seed} is not allowed: must be in [0, 2^32)")
    out = check_output_folder(args.out or default_output("optimize"))
    study = load_study(args.study)
    show = not args.quiet and not args.json

    def on_trial(index, evaluation):
        if show:
            print(_line(index, evaluation), file=sys.stderr, flush=True)

    result = optimize(study, args.trials, seed=args.seed, scheduler=args.scheduler, workers=args.workers or 2,
                      on_trial=on_trial)
    document = write_result(out, study, args.seed, result, versions())
    if args.json:
        print_json(document)
        return 0
    base = result.base
    print(f"base design ({study.protocol} protocol's): {base.mean:.3f} +- {base.seed_std:.3f} cm2 "
          f"({document['objective']}, mean over {len(study.anatomies)} anatomies and {len(study.seeds)} seeds; "
          f"+- the standard deviation over seeds)")
    if result.best is None:
        print(f"no feasible design in {len(result.trials)} trials; wrote {out}/optimize.json")
        return 0
    best = result.trials[result.best]
    spreads = document["gain_in_seed_spreads"]
    print(f"best, trial {result.best}: {_line(result.best, best).split(': ', 1)[1]}")
    print(f"gain over the base design: {document['gain_cm2']:+.3f} cm2"
          + ("" if spreads is None else f" ({spreads:+.2f} combined seed spreads)"))
    print(f"on the seeds it was chosen on (biased upward by the choice): {verdict(document['vs_base'])}")
    confirmation = document["confirmation"]
    versus, seeds = confirmation["vs_base"], ", ".join(str(s) for s in confirmation["seeds"])
    if versus["resolved"] and versus["mean"] > 0:
        print(f"the best design is better than the base design on held-out seeds {seeds}: {verdict(versus)}")
    else:
        print(f"the best design is not shown better than the base design on held-out seeds {seeds}: "
              f"{verdict(versus)}")
    print(f"wrote {out}/ (optimize.json, best-design.toml: larynx-sim coverage --design {out}/best-design.toml)")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "optimize", help="search a study's [search] ranges for the design that covers most (Optuna)",
        description="Search the design keys of STUDY.toml's [search] table for the best mean coverage (of its "
                    "target_regions, else of the whole scored surface) over its anatomies, fibers and seeds, "
                    "with Optuna's TPE sampler by ask-and-tell: each batch of trials runs side by side on the "
                    "process pool or the Dask cluster. Infeasible designs (models.sheath.feasibility) are never "
                    "simulated. Same --seed, same trials. Reports the best design as a design TOML and its "
                    "gain over the study's base design with the seed spread.")
    p.add_argument("study", metavar="STUDY.toml", help="the study file, with a [search] table")
    p.add_argument("--trials", type=int, default=20, help="designs to try (default 20)")
    p.add_argument("--seed", type=int, default=0, help="the sampler's seed (default 0)")
    add_output_folder_option(p, default="results/optimize-<time>")
    add_executor_options(p)
    p.add_argument("--json", action="store_true", help="print optimize.json instead of the summary")
    p.add_argument("--quiet", action="store_true", help="no line per trial")
    p.set_defaults(handler=cmd_optimize)
