"""Bounds on the work one command may ask for, shared by `coverage` (sim.coverage, the
CLI) and design studies (models.study), so a study accepts exactly what a coverage run
does.

LIMITS: the most configurations per run, rays per configuration and seeds per
anatomy and fiber. CONFIG_RAYS: the most configurations x rays in one run.
SEED_END: seeds are integers in [0, SEED_END). STUDY_RUNS: the most runs (designs x
anatomies x fibers x seeds) in one study. FRAME_LIMIT_MM: the largest coordinate of a
point in any input frame (a tracker's, a phantom's, a mesh's) [mm]; SHIFT_LIMIT_MM: the
largest translation of a registration [mm] (two frames of points within the frame
limit are never farther apart).
"""

LIMITS = {"configs": 1_000_000, "rays": 100_000, "seeds": 1_000}
CONFIG_RAYS = 2_000_000_000
SEED_END = 2**32
STUDY_RUNS = 10_000
MAX_CHECKPOINTS = 100  # --checkpoints counts of one run (each keeps three per-face masks)
FRAME_LIMIT_MM = 10_000.0  # 10 m: a bench, a tracker's or a scanner's frame
SHIFT_LIMIT_MM = 100_000.0

MAX_WORKERS = 256  # local worker processes of a coverage batch, a sweep or an optimisation


def max_workers() -> int:
    """The most local worker processes here: one per core (at least 2), at most
    MAX_WORKERS. A worker holds a scene, its ray engines and its tissue volume (0.3-0.6 GB
    on the shared scans), so more workers than cores would only add memory."""
    import os

    return min(MAX_WORKERS, max(2, os.cpu_count() or 1))


def check_workers(workers, name: str = "--workers") -> int:
    """`workers` if it is an integer in [1, max_workers()], else ParameterError naming it:
    the CLI's flags and the library's entry points (CoverageBatch.run, run_sweep,
    optimize) check the same bound."""
    from larynx_sim.models.errors import ParameterError

    most = max_workers()
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= most:
        raise ParameterError(f"{name} {workers!r} is not allowed: must be an integer in [1, {most}] (one worker "
                             "per core of this machine at most)")
    return workers
