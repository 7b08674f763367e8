"""Design optimisation: search a study's [search] ranges for the sheath that covers most
(`larynx-sim optimize`).

Optuna's TPE sampler (seeded: same seed, same trials) proposes designs by ask-and-tell,
`slots` trials at a time so they run side by side on the sweep's executor (a process
pool or a Dask cluster, sim.studies.sweep.open_executor). Each proposal is applied over the
study's base design (models.study.apply_design_keys) and assessed first
(models.sheath.feasibility.assess): an infeasible design is told to Optuna as failed, with its
reason, and never simulated. A feasible one runs every (anatomy, fiber, seed) job of the
study; its value is the mean over anatomies and seeds of the study's objective
(sim.studies.sweep.objective_key: the covered area, or the sum over the study's target
regions), and its spread the standard deviation over seeds of the per-seed mean.

The base design (the paper's for the paper protocol) runs the same jobs first, so the
report's gain = best - base comes with both spreads: a gain smaller than them is noise.
The best trial is the largest of many noisy means, so its difference from the base on
the seeds it was chosen on is biased upward. The verdict is therefore taken on held-out
seeds (`confirmation_seeds`: as many as the study's, following its largest): the best
design and the base run those jobs again, and their paired difference there says
whether the best design is better (resolved) or not.
The base is simulated even where it is infeasible (the lab's model of the prototype
reaches 8.5 % strain at full closure, past the default 8 %): it is the reference, not a
candidate, and its reasons are reported with it.
Trials are told in the order they were asked, whatever order they finish in, so the
sampler's history, and so every later proposal, depends on the seed only.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Executor
import dataclasses
from dataclasses import dataclass
import json
import math
from pathlib import Path

import numpy as np

from larynx_sim.analysis.seed_statistics import paired_difference
from larynx_sim.models.errors import ParameterError
from larynx_sim.models.run_limits import SEED_END, check_workers
from larynx_sim.models.sheath.design import Design, design_to_toml
from larynx_sim.models.sheath.feasibility import assess
from larynx_sim.models.study import apply_design_keys
from larynx_sim.sim.coverage.run import CoverageJob
from larynx_sim.sim.studies.sweep import objective_key, open_executor, run_job, study_job, with_target

MAX_TRIALS = 1_000  # each trial is a full set of coverage runs


@dataclass(frozen=True)
class Evaluation:
    """One design's result: values of the searched keys (file units), feasibility
    reasons (empty: feasible), and for a feasible design the objective's mean [cm2] over
    anatomies and seeds, its standard deviation over seeds, and the per-job values."""

    values: dict
    reasons: tuple[str, ...]
    mean: float | None = None
    seed_std: float | None = None
    per_job: tuple[float, ...] = ()

    def as_record(self) -> dict:
        return {"values": self.values, "feasible": not self.reasons, "reasons": list(self.reasons),
                "objective_mean_cm2": self.mean, "objective_seed_std_cm2": self.seed_std,
                "per_job_cm2": list(self.per_job)}


def _jobs(study, design: Design) -> list[tuple[str, int, CoverageJob]]:
    """(anatomy, seed, job) for every anatomy, fiber and seed of the study."""
    return [(str(anatomy), int(seed), study_job(study, design, anatomy, fiber, seed))
            for anatomy in study.anatomies for fiber in study.fibers for seed in study.seeds]


def _run_all(executor: Executor | None, jobs: list[CoverageJob]) -> list[dict]:
    """Run records of `jobs`, in order, here or on `executor`."""
    if executor is None:
        return [run_job(job) for job in jobs]
    futures = [executor.submit(run_job, job) for job in jobs]
    try:
        return [future.result() for future in futures]
    except BaseException:
        for future in futures:
            future.cancel()
        raise


def _score(study, tagged: list[tuple[str, int, CoverageJob]], records: list[dict]) -> tuple[float, float, tuple]:
    """Mean objective over all jobs, std over seeds of the per-seed mean, per-job values."""
    key, regions = objective_key(study), tuple(study.target_regions or ())
    values = [float(with_target(record, regions)[key]) for record in records]
    seeds = sorted({seed for _, seed, _ in tagged})
    per_seed = [np.mean([v for (_, s, _), v in zip(tagged, values) if s == seed]) for seed in seeds]
    std = float(np.std(per_seed, ddof=1)) if len(per_seed) > 1 else 0.0
    return round(float(np.mean(values)), 6), round(std, 6), tuple(round(v, 6) for v in values)


def _suggest(trial, search: dict) -> dict:
    """The trial's value of every searched key (file units)."""
    values = {}
    for key, (low, high, step, log) in search.items():
        if step is not None and float(step).is_integer() and float(low).is_integer():
            values[key] = trial.suggest_int(key, int(low), int(high), step=int(step))
        else:
            values[key] = trial.suggest_float(key, float(low), float(high), step=step, log=bool(log))
    return values


@dataclass(frozen=True)
class OptimizeResult:
    """The base design's evaluation, every trial's, and the best feasible trial's index."""

    base: Evaluation
    trials: tuple[Evaluation, ...]
    best: int | None
    best_design: Design | None
    confirmation: tuple[Evaluation, Evaluation] | None = None  # (base, best) on the held-out seeds
    confirmation_seeds: tuple[int, ...] = ()

    def document(self, study, seed: int) -> dict:
        best = self.trials[self.best] if self.best is not None else None
        gain = None if best is None else round(best.mean - self.base.mean, 6)
        return {
            "study": study.name, "source": study.source, "seed": seed, "objective": objective_key(study),
            "target_regions": list(study.target_regions or ()), "protocol": study.protocol,
            "anatomies": [str(a) for a in study.anatomies], "fibers": list(study.fibers),
            "seeds": [int(s) for s in study.seeds], "configs": study.configs, "rays": study.rays,
            "base": self.base.as_record(), "trials": [t.as_record() for t in self.trials],
            "best_trial": self.best, "gain_cm2": gain,
            "gain_in_seed_spreads": None if best is None or not (best.seed_std or self.base.seed_std)
            else round(gain / math.hypot(best.seed_std, self.base.seed_std), 3),
            "vs_base": None if best is None else self.versus_base(best),
            "confirmation": self.confirmation_record(),
        }

    def confirmation_record(self) -> dict | None:
        """The best design against the base on the held-out seeds: both evaluations and
        their paired difference, the verdict of the search."""
        if self.confirmation is None:
            return None
        base, best = self.confirmation
        return {"seeds": [int(s) for s in self.confirmation_seeds], "base": base.as_record(),
                "best": best.as_record(),
                "vs_base": paired_difference(dict(enumerate(best.per_job)), dict(enumerate(base.per_job)))}

    def versus_base(self, evaluation: Evaluation) -> dict:
        """`evaluation` minus the base design, run by run (the same anatomies, fibers and
        seeds: common random numbers): analysis.seed_statistics.paired_difference."""
        return paired_difference(dict(enumerate(evaluation.per_job)), dict(enumerate(self.base.per_job)))


def optimize(study, trials: int, seed: int = 0, scheduler: str | None = None, workers: int = 2,
             on_trial: Callable[[int, Evaluation], None] | None = None) -> OptimizeResult:
    """Search `study.search` for `trials` trials (see the module doc)."""
    import optuna

    if isinstance(trials, bool) or not isinstance(trials, int) or not 1 <= trials <= MAX_TRIALS:
        raise ParameterError(f"--trials {trials!r} is not allowed: must be an integer in [1, {MAX_TRIALS}]")
    check_workers(workers, "workers =")
    if not 0 <= seed < SEED_END:
        raise ParameterError(f"seed {seed!r} is not allowed: must be in [0, 2^32)")
    if not study.search:
        raise ParameterError(f"{study.source}: optimize needs a [search] table (design key = {{ low = ..., "
                             f"high = ... }})")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = optuna.samplers.TPESampler(seed=seed, n_startup_trials=min(10, max(1, trials // 2)))
    search = optuna.create_study(direction="maximize", sampler=sampler)
    held_out = confirmation_seeds(study)  # refused before the search, not after it
    done: list[Evaluation] = []
    with open_executor(scheduler, workers) as (executor, slots):
        (base,) = _evaluate_many(study, [(study.base, {})], executor, reference=True)
        while len(done) < trials:
            asked = [search.ask() for _ in range(min(slots, trials - len(done)))]
            proposals = [_suggest(trial, study.search) for trial in asked]
            designs = [(apply_design_keys(study.base, values, study.source), values) for values in proposals]
            for trial, evaluation in zip(asked, _evaluate_many(study, designs, executor)):
                if evaluation.reasons:
                    search.tell(trial, state=optuna.trial.TrialState.FAIL)
                else:
                    search.tell(trial, evaluation.mean)
                done.append(evaluation)
                if on_trial is not None:
                    on_trial(len(done) - 1, evaluation)
        feasible = [i for i, e in enumerate(done) if not e.reasons]
        best = max(feasible, key=lambda i: (done[i].mean, -i)) if feasible else None
        best_design = apply_design_keys(study.base, done[best].values, study.source) if best is not None else None
        confirmation = None
        if best_design is not None:
            confirmation = tuple(_evaluate_many(dataclasses.replace(study, seeds=held_out),
                                                [(study.base, {}), (best_design, done[best].values)], executor,
                                                reference=True))
    return OptimizeResult(base=base, trials=tuple(done), best=best, best_design=best_design,
                          confirmation=confirmation, confirmation_seeds=held_out)


def confirmation_seeds(study) -> tuple[int, ...]:
    """As many seeds as the study's, after its largest: none of them chose the best."""
    first = max(study.seeds) + 1
    if first + len(study.seeds) > SEED_END:
        raise ParameterError(f"seeds {list(study.seeds)} leave no room for the held-out seeds that confirm the "
                             f"best design: the seeds must be below {SEED_END - len(study.seeds)}")
    return tuple(range(first, first + len(study.seeds)))


def _evaluate_many(study, designs: list[tuple[Design, dict]], executor: Executor | None,
                   reference: bool = False) -> list[Evaluation]:
    """Assess each (design, searched values); simulate the feasible ones (all of them
    for the `reference`, the base to compare with, feasible or not), all their jobs at
    once so that the trials of one batch run side by side."""
    assessed = [assess(design) for design, _ in designs]
    tagged = [_jobs(study, design) if f.feasible or reference else [] for (design, _), f in zip(designs, assessed)]
    records = iter(_run_all(executor, [job for jobs in tagged for _, _, job in jobs]))
    out = []
    for (design, values), feasibility, jobs in zip(designs, assessed, tagged):
        if not jobs:
            out.append(Evaluation(values=values, reasons=tuple(feasibility.reasons)))
            continue
        mean, std, per_job = _score(study, jobs, [next(records) for _ in jobs])
        out.append(Evaluation(values=values, reasons=tuple(feasibility.reasons), mean=mean, seed_std=std,
                              per_job=per_job))
    return out


def write_result(out: Path, study, seed: int, result: OptimizeResult, versions: dict) -> dict:
    """Write optimize.json and best-design.toml (a design file `coverage --design` takes)
    into a staging folder that replaces `out` whole; return the document."""
    from larynx_sim.models.files.atomic_files import atomic_write_text, staged_folder

    document = dict(result.document(study, seed), versions=versions)
    with staged_folder(out) as staging:
        atomic_write_text(staging / "optimize.json", json.dumps(document, indent=2) + "\n")
        if result.best_design is not None:
            header = (f"# best design of {result.trials[result.best].values} after {len(result.trials)} trials "
                      f"(study {study.name}, seed {seed}); use it with larynx-sim coverage --design FILE\n")
            atomic_write_text(staging / "best-design.toml", header + design_to_toml(result.best_design))
    return document
