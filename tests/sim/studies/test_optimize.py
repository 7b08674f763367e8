"""larynx-sim optimize: seeded ask-and-tell over a study's [search] ranges."""

import json

import pytest

from larynx_sim.models.errors import ParameterError
from larynx_sim.models.study import study_from_toml
from larynx_sim.sim.cli.main import main
from larynx_sim.sim.studies import optimize as opt

STUDY = """
[study]
name = "tiny"
protocol = "paper"
configs = 100
rays = 30
seeds = [1]
fibers = ["steerable"]
anatomies = ["phantom-1"]

[search]
"sheath.n_notches" = { low = 9, high = 12, step = 1 }
"sheath.notch_width_mm" = { low = 0.90, high = 1.00 }
"""


@pytest.fixture
def study():
    return study_from_toml(STUDY, "tiny.toml")


def test_same_seed_same_trials_and_infeasible_designs_are_not_simulated(study, monkeypatch):
    calls = []
    real = opt.run_job

    def counting(job):
        calls.append(job)
        return real(job)

    monkeypatch.setattr(opt, "run_job", counting)
    first = opt.optimize(study, trials=4, seed=3, workers=1)
    simulated = len(calls)
    second = opt.optimize(study, trials=4, seed=3, workers=1)
    assert [t.as_record() for t in first.trials] == [t.as_record() for t in second.trials]
    feasible = [t for t in first.trials if not t.reasons]
    # one job (1 anatomy x 1 fiber x 1 seed) per feasible trial, plus the base design's, plus the
    # base and the best again on the held-out seed that confirms the choice
    assert simulated == len(feasible) + 1 + 2
    assert first.confirmation_seeds == (2,) and {job.params.seed for job in calls[-2:]} == {2}
    base, best = first.confirmation
    assert best.values == first.trials[first.best].values and base.mean is not None
    held_out = first.document(study, 3)["confirmation"]
    assert held_out["seeds"] == [2] and held_out["vs_base"]["n"] == 1 and not held_out["vs_base"]["resolved"]
    for trial in first.trials:
        assert (trial.mean is None) == bool(trial.reasons)
    # the lab's prototype (8.5 % strain at closure) is infeasible but still the reference
    assert first.base.reasons and first.base.mean is not None
    assert [bool(t.reasons) for t in first.trials] == [False, False, True, True]  # seed 3's proposals
    doc = first.document(study, 3)
    assert first.best is not None and first.trials[first.best].mean == max(t.mean for t in feasible)
    assert doc["gain_cm2"] == pytest.approx(first.trials[first.best].mean - first.base.mean, abs=1e-6)


def test_a_study_without_search_or_a_bad_trial_count_is_refused(study):
    bare = study_from_toml(STUDY.split("[search]")[0], "bare.toml")
    with pytest.raises(ParameterError, match=r"needs a \[search\] table"):
        opt.optimize(bare, trials=2, workers=1)
    with pytest.raises(ParameterError, match=r"--trials 0 is not allowed"):
        opt.optimize(study, trials=0, workers=1)


def test_cli_writes_a_design_file_that_coverage_takes(tmp_path, capsys):
    path = tmp_path / "tiny.toml"
    path.write_text(STUDY, encoding="utf-8")
    out = tmp_path / "opt"
    assert main(["optimize", str(path), "--trials", "2", "--seed", "1", "--workers", "1", "--out", str(out),
                 "--quiet"]) == 0
    doc = json.loads((out / "optimize.json").read_text(encoding="utf-8"))
    assert len(doc["trials"]) == 2 and doc["objective"] == "area_cm2"
    assert doc["best_trial"] is not None
    assert main(["kinematics", "--design", str(out / "best-design.toml"), "--json"]) == 0
    capsys.readouterr()
    assert main(["optimize", str(path), "--trials", "5000", "--out", str(tmp_path / "x")]) == 2
    assert "--trials 5000 is not allowed" in capsys.readouterr().err
