"""`larynx-sim sweep` (sim.studies.sweep): jobs of a study, feasibility, executors, the resumable
store, and one-line refusals. Tiny runs: phantom-1, 150 configurations, 50 rays.

models.study and models.sheath.feasibility are other modules' work: the study is built here
and handed over by a stand-in load_study, and assess is replaced by a stand-in that
marks the 6-notch design infeasible (monkeypatched onto the real modules where they
exist, else onto stand-in modules).
"""

from dataclasses import dataclass, field
import importlib
import json
import os
import sys
import types
import warnings

import pytest

from larynx_sim.models.errors import ParameterError
from larynx_sim.models.files.input_files import read_text
from larynx_sim.models.sheath.design import LAB_DESIGN, Design
from larynx_sim.sim.cli.main import main
from larynx_sim.sim.studies import sweep

try:  # binds the real assess there before a test replaces models.sheath.feasibility.assess with a stand-in
    import larynx_sim.models.sheath.design_checks  # noqa: F401
except ImportError:
    pass

FEASIBLE = LAB_DESIGN
INFEASIBLE = LAB_DESIGN.with_sheath(n_notches=6)


@dataclass(frozen=True)
class Point:
    label: str
    design: Design
    swept: dict


@dataclass(frozen=True)
class StandInStudy:
    """The fields of models.study.Study that sim.studies.sweep reads."""

    source: str
    name: str = "tiny"
    designs: tuple = (Point("n10", FEASIBLE, {"sheath.n_notches": 10}),
                      Point("n6", INFEASIBLE, {"sheath.n_notches": 6}))
    swept_keys: tuple = ("sheath.n_notches",)
    anatomies: tuple = ("phantom-1",)
    fibers: tuple = ("steerable",)
    protocol: str = "paper"
    configs: int = 150
    rays: int = 50
    seeds: tuple = (1, 2)
    target_regions: tuple = ()
    search: dict = field(default_factory=dict)
    base: Design = LAB_DESIGN
    baseline: str = "n10"


@dataclass(frozen=True)
class StandInFeasibility:
    feasible: bool
    reasons: tuple
    force_n: float

    def as_record(self) -> dict:
        return {"peak_strain_pct": 4.0, "min_bend_radius_mm": 3.0, "tendon_travel_mm": 1.7,
                "tendon_force_n": self.force_n, "passes_channel": True, "feasible": self.feasible,
                "reasons": list(self.reasons)}


def stand_in_assess(design: Design) -> StandInFeasibility:
    if design.sheath.n_notches == 6:
        return StandInFeasibility(False, ("peak strain 9.1 % > 8 % (superelastic limit)",), 2.0)
    return StandInFeasibility(True, (), 0.1 * design.sheath.n_notches)


def _module(monkeypatch, name: str):
    """The real larynx_sim.models.<name>, else an empty stand-in in sys.modules."""
    full = f"larynx_sim.models.{name}"
    try:
        return importlib.import_module(full)
    except ImportError:
        module = types.ModuleType(full)
        monkeypatch.setitem(sys.modules, full, module)
        return module


class Studies:
    """Study files of the test: a placeholder file per study, read by a stand-in load_study."""

    def __init__(self, monkeypatch):
        self.by_path = {}
        monkeypatch.setattr(_module(monkeypatch, "study"), "load_study", self.load, raising=False)
        monkeypatch.setattr(_module(monkeypatch, "sheath.feasibility"), "assess", stand_in_assess, raising=False)

    def load(self, path):
        read_text(path, "study file")  # a missing file: InputFileError, as the real one
        return self.by_path[str(path)]

    def write(self, path, **changes) -> str:
        path.write_text("# stand-in study\n", encoding="utf-8")
        self.by_path[str(path)] = StandInStudy(source=str(path), **changes)
        return str(path)


@pytest.fixture
def studies(monkeypatch):
    return Studies(monkeypatch)


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def without_timings(value):
    """`value` with every key ending in _s left out, at any depth."""
    if isinstance(value, dict):
        return {k: without_timings(v) for k, v in value.items() if not k.endswith("_s")}
    if isinstance(value, list):
        return [without_timings(v) for v in value]
    return value


def sweep_json(out) -> dict:
    return json.loads((out / "sweep.json").read_text(encoding="utf-8"))


def counting(monkeypatch, name: str, fail_at: int | None = None) -> list:
    """Replace sweep.<name> by a wrapper that records its jobs (and raises Ctrl-C at
    call number `fail_at`)."""
    calls, real = [], getattr(sweep, name)

    def wrapper(job, *args, **kwargs):
        calls.append(job)
        if len(calls) == fail_at:
            raise KeyboardInterrupt
        return real(job, *args, **kwargs)

    monkeypatch.setattr(sweep, name, wrapper)
    return calls


def test_infeasible_designs_are_listed_and_not_simulated(studies, tmp_path, capsys, monkeypatch):
    calls = counting(monkeypatch, "run_coverage")
    out = tmp_path / "out"
    code, stdout, err = run(capsys, "sweep", studies.write(tmp_path / "s.toml"), "--out", str(out), "--workers", "1",
                            "--json")
    assert code == 0, err
    document = json.loads(stdout)
    assert document == sweep_json(out)
    assert [job.description.design for job in calls] == [FEASIBLE, FEASIBLE]
    assert [(j["design"], j["anatomy"], j["fiber"], j["seed"]) for j in document["jobs"]] == [
        ("n10", "phantom-1", "steerable", 1), ("n10", "phantom-1", "steerable", 2)]
    assert all(j["configs"] == 150 and j["rays_per_config"] == 50 and j["protocol"] == "paper"
               for j in document["jobs"])
    n10, n6 = document["designs"]
    assert n10["simulated"] and not n6["simulated"] and n6["feasibility"]["reasons"] == [
        "peak strain 9.1 % > 8 % (superelastic limit)"]
    assert {r["design"] for r in document["summary"]} == {"n10"}
    assert any(r["region"] == "vocal_folds_superior" for r in document["summary"])
    whole = next(r for r in document["summary"] if r["region"] is None)
    assert whole["seeds"] == [1, 2] and whole["area_cm2_mean"] > 0
    assert document["per_design"]["steerable"]["front"] == ["n10"]
    stored = sorted(p.stem for p in (out / "jobs").glob("*.json"))
    assert stored == sorted(j["key"] for j in document["jobs"])
    lines = (out / "sweep.csv").read_text(encoding="utf-8").splitlines()
    assert len(lines) == 3 and lines[0].startswith("design,sheath.n_notches,anatomy,fiber")
    assert "peak strain 9.1 %" in lines[2] and ",,," in lines[2]  # no coverage for the infeasible design
    assert document["plots"] == ["coverage_vs_sheath.n_notches.png", "pareto_steerable.png"]
    for name in document["plots"]:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_dask_cluster_gives_the_process_pool_s_sweep_json(studies, tmp_path, capsys):
    import logging

    from distributed import LocalCluster

    path = studies.write(tmp_path / "s.toml")
    code, _, err = run(capsys, "sweep", path, "--out", str(tmp_path / "pool"), "--workers", "2", "--quiet")
    assert code == 0, err
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster:
        code, _, err = run(capsys, "sweep", path, "--out", str(tmp_path / "dask"), "--scheduler",
                           cluster.scheduler_address, "--quiet")
    assert code == 0, err
    pool, dask = sweep_json(tmp_path / "pool"), sweep_json(tmp_path / "dask")
    assert without_timings(pool) == without_timings(dask) and len(pool["jobs"]) == 2


def test_an_interrupted_sweep_resumes_without_recomputing(studies, tmp_path, capsys, monkeypatch):
    path = studies.write(tmp_path / "s.toml", fibers=("steerable", "traditional"))
    out = tmp_path / "out"
    first = counting(monkeypatch, "run_mapped_job", fail_at=3)
    code, _, err = run(capsys, "sweep", path, "--out", str(out), "--workers", "1")
    assert code == 130 and err.strip() == "larynx-sim sweep: interrupted"
    kept = {p.stem for p in (out / "jobs").glob("*.json")}
    assert len(first) == 3 and len(kept) == 2 and not (out / "sweep.json").exists()

    resumed = counting(monkeypatch, "run_mapped_job")
    code, stdout, err = run(capsys, "sweep", path, "--out", str(out), "--workers", "1", "--resume")
    assert code == 0, err
    assert "2 jobs computed, 2 reused" in stdout
    recomputed = {sweep.job_key(sweep.job_description(job)) for job in resumed}
    assert len(resumed) == 2 and resumed[0] == first[2] and not recomputed & kept  # the 3rd and the 4th only
    document = sweep_json(out)
    assert {j["key"] for j in document["jobs"]} == kept | recomputed

    whole = counting(monkeypatch, "run_mapped_job")
    code, _, err = run(capsys, "sweep", path, "--out", str(tmp_path / "whole"), "--workers", "1")
    assert code == 0, err
    assert len(whole) == 4
    assert without_timings(document) == without_timings(sweep_json(tmp_path / "whole"))
    assert sorted(p.name for p in (out / "jobs").iterdir()) == sorted(
        p.name for p in (tmp_path / "whole" / "jobs").iterdir())


def test_a_failed_job_keeps_the_others_and_is_one_line(studies, tmp_path, capsys, monkeypatch):
    real = sweep.run_mapped_job

    def fails_for_seed_1(job):
        if job.params.seed == 1:
            raise ParameterError("the start collides")
        return real(job)

    monkeypatch.setattr(sweep, "run_mapped_job", fails_for_seed_1)
    out = tmp_path / "out"
    code, _, err = run(capsys, "sweep", studies.write(tmp_path / "s.toml"), "--out", str(out), "--workers", "1")
    assert code == 2 and len(err.splitlines()) == 1
    assert "1 of 2 jobs failed; first: design n10, phantom-1, steerable, seed 1" in err and "--resume" in err
    assert len(list((out / "jobs").glob("*.json"))) == 1


def test_a_bad_scheduler_address_is_one_line_exit_2(studies, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sweep, "CONNECT_TIMEOUT_S", 1.0)
    path = studies.write(tmp_path / "s.toml")
    for address in ("tcp://127.0.0.1:1", "nonsense"):
        code, out, err = run(capsys, "sweep", path, "--out", str(tmp_path / "out"), "--scheduler", address)
        assert code == 2 and out == "" and len(err.splitlines()) == 1
        assert err.startswith(f"larynx-sim sweep: error: --scheduler '{address}': no Dask scheduler reached")
    assert not (tmp_path / "out").exists()


def test_a_missing_study_file_is_one_line_exit_2(tmp_path, capsys, monkeypatch):
    try:
        importlib.import_module("larynx_sim.models.study")
    except ImportError:
        Studies(monkeypatch)
    code, out, err = run(capsys, "sweep", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "out"))
    assert code == 2 and out == "" and len(err.splitlines()) == 1
    assert err.startswith("larynx-sim sweep: error:") and "nope.toml" in err


def test_resume_needs_an_earlier_sweep(studies, tmp_path, capsys):
    code, _, err = run(capsys, "sweep", studies.write(tmp_path / "s.toml"), "--out", str(tmp_path / "new"),
                       "--resume")
    assert code == 2 and len(err.splitlines()) == 1 and "not an earlier sweep output" in err


def test_the_job_key_covers_what_makes_the_result():
    from dataclasses import replace

    from larynx_sim.sim.coverage.run import CoverageJob, CoverageParams
    from larynx_sim.sim.scene.builder import SceneDescription

    job = CoverageJob(SceneDescription(anatomy="phantom-1", design=FEASIBLE), CoverageParams(configs=150, rays=50))
    key = sweep.job_key(sweep.job_description(job))
    assert key == sweep.job_key(sweep.job_description(CoverageJob(job.description, job.params)))
    others = [replace(job, params=replace(job.params, seed=1)), replace(job, params=replace(job.params, rays=51)),
              replace(job, description=replace(job.description, design=INFEASIBLE)),
              replace(job, description=replace(job.description, instrument="traditional"))]
    assert len({key} | {sweep.job_key(sweep.job_description(j)) for j in others}) == 5


def test_the_pareto_front_keeps_the_undominated_by_cost():
    points = [{"design": "a", "cost": 1.0, "mean": 2.0}, {"design": "b", "cost": 2.0, "mean": 3.0},
              {"design": "c", "cost": 2.5, "mean": 2.5}, {"design": "d", "cost": 0.5, "mean": 1.0}]
    assert sweep._pareto(points) == ["d", "a", "b"]
    # costs equal but for round-off: the lower coverage is dominated
    tie = [{"design": "x", "cost": 1.2100000000001, "mean": 7.53}, {"design": "y", "cost": 1.21, "mean": 7.58}]
    assert sweep._pareto(tie) == ["y"]


@pytest.mark.skipif(os.environ.get("LARYNX_SIM_SLOW_TESTS") != "1",
                    reason="four pools and clusters started (20 s): set LARYNX_SIM_SLOW_TESTS=1")
def test_bench_sweep_times_the_pool_and_dask():
    from larynx_sim.sim.bench.sweep import bench_sweep

    bench = bench_sweep(jobs=2, configs=100, rays=50)
    figures = bench.as_dict()
    assert set(figures["pool_s"]) == set(figures["dask_s"]) == {1, 2}
    assert all(v > 0 for v in figures["jobs_per_minute"].values())
    assert figures["dask_speedup_2_vs_1"] > 0 and isinstance(figures["dask_overhead_per_job_s"], float)


REAL_STUDY = """\
[study]
configs = 150
rays = 50
seeds = [1, 2]
fibers = ["steerable"]
anatomies = ["phantom-1"]

[grid]
"sheath.n_notches" = [10, 6]
"""


def test_a_study_file_through_the_real_loader(tmp_path, capsys, monkeypatch):
    study = pytest.importorskip("larynx_sim.models.study")
    feasibility = pytest.importorskip("larynx_sim.models.sheath.feasibility")
    monkeypatch.setattr(feasibility, "assess", stand_in_assess)
    path = tmp_path / "tiny.toml"
    path.write_text(REAL_STUDY, encoding="utf-8")
    with warnings.catch_warnings():  # the loader's DesignWarnings about the 6-notch design
        warnings.simplefilter("ignore")
        designs = study.load_study(path).designs
    assert [p.swept for p in designs] == [{"sheath.n_notches": 10}, {"sheath.n_notches": 6}]
    code, stdout, err = run(capsys, "sweep", str(path), "--out", str(tmp_path / "out"), "--workers", "1", "--json")
    assert code == 0, err
    document = json.loads(stdout)
    assert [d["simulated"] for d in document["designs"]] == [True, False]
    assert [(j["fiber"], j["seed"]) for j in document["jobs"]] == [("steerable", 1), ("steerable", 2)]
