"""`larynx-sim bench`: every figure timed on this machine and printed with it.

- suite: `BENCHMARKS` and `run_benchmarks(...)`: settle, collision queries, rays, one
  paper and one strict run, Table II, rendering, physics contacts, reach;
- sweep: design-study throughput on the process pool and on Dask;
- report: the main job's review page, its size and opening time in headless Chromium.

Imports every other package but cli.
"""
