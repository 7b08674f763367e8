"""Design studies: many designs, anatomies, fibers and seeds as coverage jobs.

- sweep: `run_sweep(study, out)`: every feasible (design, anatomy, fiber, seed) of a
  study file on a process pool or a Dask cluster, resumable, with its table, CSV,
  JSON, plots and review page;
- optimize: `optimize(study, trials)`: Optuna's ask-and-tell over the study's
  [search] ranges.

Imports `coverage`.
"""
