"""`larynx-sim sweep`: a design study (sim.studies.sweep), on a process pool or a Dask cluster."""

from __future__ import annotations

import argparse
import sys

from larynx_sim.sim.cli.options import (
    add_executor_options,
    add_output_folder_option,
    announce_cost,
    check_executor_options,
    coverage_seconds,
    print_json,
)


class ProgressBar:
    """A tqdm bar on stderr when it is a terminal and not --quiet: jobs done of all,
    running and failed in the postfix, ETA from the jobs computed here; else silent."""

    def __init__(self, quiet: bool):
        self.enabled = not quiet and sys.stderr.isatty()
        self.bar = None

    def __call__(self, progress) -> None:
        if not self.enabled:
            return
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(total=progress.total, initial=progress.done, desc="sweep jobs", unit="job",
                            file=sys.stderr)
        self.bar.set_postfix(done=progress.done, running=progress.running, failed=progress.failed, refresh=False)
        self.bar.update(progress.done + progress.failed - self.bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _cell(entry: dict | None) -> str:
    return "-" if entry is None else f"{entry['mean']:.2f} +- {entry['std']:.2f}"


def _versus(point: dict | None) -> str:
    """The paired difference from the baseline: mean [95 % interval], and whether resolved."""
    if point is None or "vs_baseline" not in point:
        return "-"
    d = point["vs_baseline"]
    ci = d["ci95"]
    where = "" if ci is None else f" [{ci[0]:+.2f}, {ci[1]:+.2f}]"
    return f"{d['mean']:+.2f}{where} {'resolved' if d['resolved'] else 'not resolved'}"


def sweep_table(document: dict) -> str:
    """Rows: designs; columns: feasibility, each fiber's objective (mean +- std over
    anatomies and seeds, * on the Pareto front) and its paired difference from the
    baseline design (mean [95 % interval], resolved when the interval excludes 0), the
    mechanical cost; then the reasons of each infeasible design."""
    from larynx_sim.analysis.tables import format_table

    fibers = list(document["per_design"])
    cost_key = document["mechanical_cost"]
    baseline = document["study"].get("baseline", "")
    headers = (["design", "feasible"] + [f"{f}_{document['objective']}" for f in fibers]
               + [f"{f}_vs_{baseline}" for f in fibers] + [cost_key])
    rows, notes = [], []
    for design in document["designs"]:
        label, record = design["label"], design["feasibility"]
        cells, versus = [], []
        for fiber in fibers:
            entry = document["per_design"][fiber]
            point = next((p for p in entry["points"] if p["design"] == label), None)
            cells.append(_cell(point) + (" *" if label in entry["front"] else ""))
            versus.append("baseline" if label == baseline else _versus(point))
        cost = record.get(cost_key)
        rows.append([label, "yes" if design["simulated"] else "no", *cells, *versus,
                     "-" if cost is None else f"{cost:.3g}"])
        notes += [f"  {label}: {reason}" for reason in record.get("reasons") or []]
    return format_table(headers, rows) + ("\n\nnot simulated:\n" + "\n".join(notes) if notes else "")


def _time_header(document: dict) -> str:
    """How long the study took here and how long it takes per core: the runs' own
    times (scene, sampling, rays) summed, which one core would need for all of them."""
    jobs = document["jobs"]
    per_core = sum(j.get("scene_s", 0.0) + j.get("sampling_s", 0.0) + j.get("rays_s", 0.0) for j in jobs)
    mean = per_core / len(jobs) if jobs else 0.0
    return (f"{document['study']['name']}: {len(jobs)} runs in {document['elapsed_s']:.0f} s here; on one core "
            f"the same study takes about {per_core / 60.0:.1f} min ({mean:.1f} s a run)")


def cmd_sweep(args: argparse.Namespace) -> int:
    from larynx_sim.models.files.atomic_files import check_output_folder
    from larynx_sim.models.study import load_study
    from larynx_sim.sim.studies.sweep import DEFAULT_WORKERS, run_sweep

    check_executor_options(args)
    check_output_folder(args.out)
    study = load_study(args.study)
    runs = len(study.designs) * len(study.anatomies) * len(study.fibers) * len(study.seeds)
    workers = args.workers or DEFAULT_WORKERS
    announce_cost("sweep", coverage_seconds(runs, study.configs, study.rays, workers),
                  f"at most {runs} runs of {study.configs} configurations x {study.rays} rays"
                  + ("" if args.scheduler else f" on {workers} worker(s)") + " (infeasible designs and stored jobs "
                  "are not run)")
    bar = ProgressBar(args.quiet)
    try:
        result = run_sweep(study, args.out, scheduler=args.scheduler, workers=args.workers or DEFAULT_WORKERS,
                           resume=args.resume, on_progress=bar, report=not args.no_report,
                           force=args.force)
    finally:
        bar.close()
    if result.report_failure:
        print(f"larynx-sim sweep: warning: not written: report.html: {result.report_failure} (the rest is written)",
              file=sys.stderr)
    if args.json:
        print_json(result.document)
        return 0
    print(_time_header(result.document))
    print(sweep_table(result.document))
    print(f"\n{result.computed} jobs computed, {result.reused} reused; * on the Pareto front "
          f"(cost: {result.document['mechanical_cost']})")
    written = not (args.no_report or result.report_failure)
    report = ", report.html (open it in a browser) with designs/*.toml" if written else ""
    print(f"wrote {result.out}/ (sweep.json, sweep.csv, {len(result.document['plots'])} plots, jobs/{report})")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep", help="design study: coverage of every design point, on a process pool or a Dask cluster",
        description="Run a design study: every design point of STUDY.toml on every anatomy, fiber and seed, "
                    "after a mechanical feasibility check (infeasible designs are listed with their reasons, not "
                    "simulated). Each finished job is kept in DIR/jobs/ at once, so an interrupted sweep continues "
                    "with --resume; DIR belongs to one study (its hash in DIR/study.json) and one sweep at a time (a "
                    "lock); at the end DIR is replaced whole by sweep.json, sweep.csv, the plots "
                    "(coverage against each swept parameter, the Pareto front of coverage against tendon force) "
                    "and the study's jobs.")
    p.add_argument("study", metavar="STUDY.toml", help="the study file (designs, anatomies, fibers, seeds)")
    add_output_folder_option(p)
    add_executor_options(p)
    p.add_argument("--resume", action="store_true",
                   help="reuse the finished jobs in DIR/jobs/ of an earlier (or interrupted) sweep of the same study "
                        "into DIR")
    p.add_argument("--force", action="store_true",
                   help="replace DIR where it holds another study's sweep or another output (refused without it: "
                        "a folder belongs to one study, whose finished jobs are never lost or mixed)")
    p.add_argument("--json", action="store_true", help="print sweep.json instead of the table")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--no-report", action="store_true",
                   help="do not write DIR/report.html, the design-review page (`larynx-sim report DIR` writes it)")
    p.set_defaults(handler=cmd_sweep)
