import importlib
import json
import os
from pathlib import Path
import subprocess
import sys

import mujoco
import pytest

from larynx_sim.models.files.atomic_files import RUN_MARKER
from larynx_sim.sim.cli.main import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_kinematics_json_has_the_documented_keys(capsys):
    code, out, _ = run(capsys, "kinematics", "--json")
    assert code == 0
    doc = json.loads(out)
    for key in ("neutral_axis_mm", "phi_max_deg", "min_bend_radius_mm", "tendon_full_closure_mm",
                "steering_length_mm"):
        assert isinstance(doc[key], float)
    assert doc["phi_max_deg"] == pytest.approx(107.15, abs=0.06)
    assert doc["versions"]["mujoco"] == mujoco.__version__
    dls = [s["dl_mm"] for s in doc["steps"]]
    assert dls[:3] == [0.0, 0.1, 0.2] and dls[-1] == doc["tendon_full_closure_mm"]
    assert set(doc["steps"][0]) == {"dl_mm", "phi_deg", "tip_x_mm", "tip_z_mm"}


def test_kinematics_table_is_readable(capsys):
    code, out, _ = run(capsys, "kinematics")
    assert code == 0
    assert "107.16 deg" in out and "dl_mm" in out and "1.7130" in out


@pytest.mark.parametrize("use_second", [False, True])
def test_compare_sim_meets_the_agreement_targets(capsys, second_design_file, use_second):
    argv = ["kinematics", "--compare-sim", "--json"] + (["--design", str(second_design_file)] if use_second else [])
    code, out, _ = run(capsys, *argv)
    assert code == 0
    doc = json.loads(out)
    assert doc["design"]["sheath"]["n_notches"] == (6 if use_second else 10)
    for step in doc["steps"]:
        assert abs(step["phi_sim_deg"] - step["phi_deg"]) <= 1.0
        assert step["tip_error_mm"] <= 0.10


def test_same_command_same_json(capsys):
    first = run(capsys, "kinematics", "--json", "--compare-sim")[1]
    second = run(capsys, "kinematics", "--json", "--compare-sim")[1]
    assert first == second


def test_bad_design_gives_one_line_and_exit_2(capsys, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[sheath]\nnotch_width_mm = 2.0\n", encoding="utf-8")
    code, out, err = run(capsys, "kinematics", "--design", str(bad))
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and "notch_width_mm = 2" in err and "leave material" in err


def test_entry_point_prints_no_traceback(tmp_path):
    result = subprocess.run([sys.executable, "-m", "larynx_sim.sim.cli.main", "kinematics",
                             "--design", str(tmp_path / "missing.toml")], capture_output=True, text=True,
                            encoding="utf-8")
    assert result.returncode == 2
    assert "Traceback" not in result.stderr and "does not exist" in result.stderr


def test_build_sheath_only_writes_a_scene_that_reloads(capsys, tmp_path, second_design_file):
    code, out, _ = run(capsys, "build", "--sheath-only", "--out", str(tmp_path / "m"),
                       "--design", str(second_design_file))
    assert code == 0 and "scene.xml" in out
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "m" / "scene.xml"))
    assert model.njnt == 6 and model.ntendon == 1 and model.nu == 1


def test_build_larynx_scene_writes_assets_and_reuses_hulls(capsys, tmp_path, phantom_scenes):
    code, out, _ = run(capsys, "build", "--anatomy", "phantom-1", "--fiber", "traditional",
                       "--out", str(tmp_path / "scene"))
    assert code == 0 and "reused from cache" in out
    assert (tmp_path / "scene" / "assets" / "tissue_visual.obj").exists()
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "scene" / "scene.xml"))
    expected = phantom_scenes["traditional"].model
    assert (model.ngeom, model.njnt, model.nmesh) == (expected.ngeom, expected.njnt, expected.nmesh)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("start").id)
    mujoco.mj_forward(model, data)
    assert data.ncon == 0 and model.camera("endoscope/camera").id >= 0


@pytest.mark.parametrize("argv, message", [
    (["--anatomy", "no-such-larynx"], "phantom-1"),
    (["--anatomy", "phantom-1", "--entry-mm", "1,2"], "--entry-mm"),
])
def test_build_with_bad_anatomy_writes_nothing(capsys, tmp_path, argv, message):
    code, _, err = run(capsys, "build", *argv, "--out", str(tmp_path / "m"))
    assert code == 2 and message in err and err.count("\n") == 1
    assert not (tmp_path / "m").exists()


def test_bench_reports_machine_and_settle_time(capsys):
    code, out, _ = run(capsys, "bench", "--repeats", "5", "--only", "settle", "--json")
    assert code == 0
    doc = json.loads(out)
    assert doc["machine"]
    names = {r["name"]: r for r in doc["results"]}
    assert names["settle_from_rest"]["repeats"] == 5
    assert 0 < names["settle_from_rest"]["median_s"]


def test_bad_numeric_flags_exit_2(capsys):
    assert run(capsys, "kinematics", "--step-mm", "0")[0] == 2
    assert run(capsys, "bench", "--repeats", "0")[0] == 2


def test_a_step_that_would_take_unbounded_time_is_refused_with_its_bound(capsys):
    code, out, err = run(capsys, "kinematics", "--step-mm", "1e-9")
    assert code == 2 and out == "" and err.count("\n") == 1
    assert "must be >= 0.000171 mm (at most 10000 steps" in err


def _without_timings(doc):
    for run in doc["runs"]:
        for key in [k for k in run if k.endswith("_s")]:
            del run[key]
    return doc


def test_coverage_writes_every_output_and_repeats_itself(capsys, tmp_path, phantom_scenes):
    argv = ["coverage", "--anatomy", "phantom-1", "--configs", "80", "--rays", "100", "--seed", "4", "--quiet"]
    code, out, _ = run(capsys, *argv, "--workers", "1", "--out", str(tmp_path / "a"))
    assert code == 0 and "phantom-1" in out and "steerable/traditional" in out and "ventricles" in out
    doc = json.loads((tmp_path / "a" / "coverage.json").read_text(encoding="utf-8"))
    assert set(doc) == {"summary", "runs", "parameters", "versions", "pictures"}
    pictures = doc["pictures"]
    assert sorted(pictures) == ["phantom-1_steerable.png", "phantom-1_traditional.png", "report.html"]
    assert pictures["report.html"] == {"written": True}
    for entry in pictures.values():  # where this process has no GL, the reason says so
        assert entry == {"written": True} or entry["reason"].startswith("offscreen rendering is unavailable")
    names = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert names == sorted([RUN_MARKER, "coverage.csv", "coverage.json", "phantom-1_steerable.ply",
                            "phantom-1_traditional.ply", "summary.csv",
                            *(name for name, entry in pictures.items() if entry["written"])])
    assert doc["versions"]["mujoco"] == mujoco.__version__ and doc["parameters"]["protocol"] == "paper"
    first = doc["runs"][0]
    for key in ("anatomy", "fiber", "protocol", "configs", "rays_per_config", "seed", "area_cm2", "laser_cm2",
                "paper_cm2", "strict_cm2", "scored_area_cm2", "faces_covered", "regions", "sampling_s", "rays_s"):
        assert key in first
    assert first["area_cm2"] == first["paper_cm2"]
    assert first["strict_cm2"] <= first["laser_cm2"] and first["paper_cm2"] <= first["laser_cm2"]
    assert first["beam_cone_deg"] == pytest.approx(40.0) and doc["runs"][1]["beam_cone_deg"] == pytest.approx(60.0)
    assert set(first["regions"]) == {"supraglottis", "false_folds", "ventricles", "vocal_folds_superior",
                                     "vocal_folds_inferior", "subglottis"}
    assert sum(r["area_cm2"] for r in first["regions"].values()) == pytest.approx(first["area_cm2"], abs=1e-4)
    code, out, _ = run(capsys, *argv, "--workers", "2", "--json", "--out", str(tmp_path / "b"))
    assert code == 0
    again = json.loads(out)
    assert {k: v["written"] for k, v in again.pop("pictures").items()} == {k: v["written"] for k, v in
                                                                           doc.pop("pictures").items()}
    assert _without_timings(again) == _without_timings(doc)  # same seed, same JSON, any workers


@pytest.mark.parametrize("flag, value, message", [("--configs", "0", "--configs 0"),
                                                   ("--laser-range-mm", "nan", "--laser-range-mm nan"),
                                                   ("--workers", "0", "--workers 0")])
def test_coverage_bad_flags_exit_2_and_write_nothing(capsys, tmp_path, flag, value, message):
    code, _, err = run(capsys, "coverage", flag, value, "--out", str(tmp_path / "x"))
    assert code == 2 and message in err
    assert not (tmp_path / "x").exists()


# --- output folders: one run each, the same through the library ------------------------

SMALL = ["coverage", "--anatomy", "phantom-1", "--fiber", "steerable", "--configs", "200", "--rays", "50",
         "--quiet", "--workers", "1"]


def _fake_picture(path, mesh, covered, **_):
    """A stand-in for the GL picture: the covered mask, so the bytes depend on the run."""
    import numpy as np

    from larynx_sim.models.files.atomic_files import atomic_write_bytes

    return atomic_write_bytes(path, b"PNG?" + np.packbits(np.asarray(covered, dtype=bool)).tobytes())


def _no_gl(path, mesh, covered, **_):
    from larynx_sim.sim.render.coverage_picture import RenderError

    raise RenderError("offscreen rendering is unavailable (GL backend egl): test")


def test_a_second_coverage_run_replaces_the_folder_whole(capsys, tmp_path, monkeypatch, phantom_scenes):
    from larynx_sim.sim.render import coverage_picture

    out = tmp_path / "cov"
    monkeypatch.setattr(coverage_picture, "render_coverage_png", _fake_picture)
    assert run(capsys, *SMALL, "--seed", "1", "--out", str(out))[0] == 0
    assert (out / "phantom-1_steerable.png").exists()
    monkeypatch.setattr(coverage_picture, "render_coverage_png", _no_gl)
    code, stdout, err = run(capsys, *SMALL, "--seed", "2", "--out", str(out))
    assert code == 0 and "steerable" in stdout
    assert sorted(p.name for p in out.iterdir()) == [RUN_MARKER, "coverage.csv", "coverage.json",
                                                    "phantom-1_steerable.ply", "report.html",
                                                    "summary.csv"]  # no old PNG
    doc = json.loads((out / "coverage.json").read_text(encoding="utf-8"))
    assert [r["seed"] for r in doc["runs"]] == [2] and doc["parameters"]["seeds"] == [2]
    assert doc["pictures"] == {"phantom-1_steerable.png": {
        "written": False, "reason": "offscreen rendering is unavailable (GL backend egl): test"},
        "report.html": {"written": True}}
    assert err.count("\n") == 1 and "warning" in err and "phantom-1_steerable.png" in err and "test" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cov"]  # no staging or retired folder left


def test_the_library_writes_the_folder_the_cli_writes(capsys, tmp_path, monkeypatch, phantom_scenes):
    from larynx_sim.models.sheath.design import LAB_DESIGN
    from larynx_sim.sim.coverage.outputs import CoverageBatch
    from larynx_sim.sim.coverage.run import CoverageJob, CoverageParams
    from larynx_sim.sim.render import coverage_picture
    from larynx_sim.sim.scene.builder import SceneDescription

    monkeypatch.setattr(coverage_picture, "render_coverage_png", _fake_picture)
    code, out, _ = run(capsys, *SMALL, "--seed", "3", "--json", "--out", str(tmp_path / "cli"))
    assert code == 0
    jobs = [CoverageJob(SceneDescription(anatomy="phantom-1", instrument="steerable", design=LAB_DESIGN),
                        CoverageParams(configs=200, rays=50, seed=3))]
    document = CoverageBatch.run(jobs).write(tmp_path / "lib")
    cli, lib = tmp_path / "cli", tmp_path / "lib"
    names = sorted(p.name for p in cli.iterdir())
    assert names == sorted(p.name for p in lib.iterdir())
    assert "phantom-1_steerable.png" in names and "phantom-1_steerable.ply" in names
    for name in names:
        if name != "coverage.json":
            assert (cli / name).read_bytes() == (lib / name).read_bytes(), name
    written = json.loads((lib / "coverage.json").read_text(encoding="utf-8"))
    assert written == document
    from_cli = json.loads((cli / "coverage.json").read_text(encoding="utf-8"))
    assert _without_timings(written) == _without_timings(from_cli)
    assert _without_timings(json.loads(out)) == _without_timings(written)


@pytest.mark.parametrize("command", ["coverage", "phantom", "build", "calibrate"])
def test_help_says_an_earlier_output_is_replaced_and_an_own_folder_refused(capsys, command):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "earlier larynx-sim output folder there is replaced whole" in text
    assert "non-empty folder of your own is refused" in text


# --- a bad --out is found before anything is computed ----------------------------------

class Computed(Exception):
    """Raised by the computation a bad --out must prevent."""


def _must_not_run(*args, **kwargs):
    raise Computed("the computation ran before --out was checked")


# (argv with FILE for a plain file and OWN for a folder of the user's, function that must not run, message)
BAD_OUT = [
    (["build", "--sheath-only", "--out", "FILE/sub"], "larynx_sim.models.scene.build_sheath_only_scene",
     "--out 'FILE/sub' cannot be created"),
    (["build", "--out", "OWN"], "larynx_sim.sim.scene.builder.build", "did not write and it is not empty"),
    (["coverage", "--configs", "200", "--rays", "50", "--out", "FILE"],
     "larynx_sim.sim.coverage.outputs.run_coverage_batch", "--out 'FILE' exists and is not a folder"),
    (["calibrate", "bench.csv", "--out", "FILE/sub"], "larynx_sim.analysis.calibration_fit.calibration_report",
     "cannot be created"),
    (["phantom", "--anatomy", "phantom-1", "--registration", "T.json", "--tip-poses", "p.csv", "--out", "OWN"],
     "larynx_sim.sim.coverage.phantom_experiment.run_phantom_experiment", "did not write and it is not empty"),
    (["register", "--phantom-fiducials", "a.csv", "--mesh-fiducials", "b.csv", "--out", "OWN"],
     "larynx_sim.analysis.registration.register_points", "--out 'OWN' is a folder: give a file name"),
    (["render", "--sheath-only", "--dl-mm", "0.5", "--still", "FILE/x.png"],
     "larynx_sim.sim.render.sheath_photo.write_sheath_still", "--still 'FILE/x.png' cannot be created"),
]


@pytest.mark.parametrize("argv, computation, message", BAD_OUT, ids=[a[0] + "-" + a[-1] for a, _, _ in BAD_OUT])
def test_bad_out_is_one_line_exit_2_before_the_computation(capsys, tmp_path, monkeypatch, argv, computation,
                                                            message):
    module, name = computation.rsplit(".", 1)
    monkeypatch.setattr(importlib.import_module(module), name, _must_not_run)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "FILE").write_text("x", encoding="utf-8")
    (tmp_path / "OWN").mkdir()
    (tmp_path / "OWN" / "mine.txt").write_text("mine", encoding="utf-8")
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == "" and err.count("\n") == 1 and message in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["FILE", "OWN"]
    assert [p.name for p in (tmp_path / "OWN").iterdir()] == ["mine.txt"]


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux /proc")
def test_build_into_proc_is_refused(capsys):
    code, _, err = run(capsys, "build", "--sheath-only", "--out", "/proc/larynx-sim-x")
    assert code == 2 and err.count("\n") == 1 and "nothing can be created in '/proc'" in err


# --- exit codes: bad input 2, our own failure 1, Ctrl-C 130 ----------------------------

def _one_internal_line(err: str, kind: str) -> str:
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert f"internal error: {kind}" in err and "failure of larynx-sim, not of your input" in err
    assert f"mujoco {mujoco.__version__}" in err and "python " in err and "larynx-sim 0." in err
    assert "command line" in err and "--debug" in err
    return err


def test_an_injected_physics_divergence_exits_1_with_one_line(capsys, monkeypatch):
    from larynx_sim.models.errors import PhysicsError
    from larynx_sim.sim.physics.sheath_sim import SheathSimulator

    def diverge(self, displacement, max_steps=0):
        raise PhysicsError("the simulation diverged at dl = 0.1 mm")

    monkeypatch.setattr(SheathSimulator, "settle", diverge)
    code, out, err = run(capsys, "kinematics", "--compare-sim")
    assert code == 1 and out == ""
    assert "PhysicsError: the simulation diverged at dl = 0.1 mm" in _one_internal_line(err, "PhysicsError")


def test_the_settle_error_of_sheath_sim_is_an_internal_failure(capsys, monkeypatch):
    from larynx_sim.sim.physics import sheath_sim

    def no_settle(self, displacement, max_steps=0):
        raise sheath_sim.SettleError("sheath did not settle within 5000 steps")

    monkeypatch.setattr(sheath_sim.SheathSimulator, "settle", no_settle)
    code, _, err = run(capsys, "kinematics", "--compare-sim")
    assert code == 1
    _one_internal_line(err, "SettleError")


def test_an_injected_gl_failure_exits_1_with_one_line(capsys, tmp_path, monkeypatch):
    from larynx_sim.sim.render import offscreen

    def no_gl(self, *args, **kwargs):
        raise offscreen.RenderError("offscreen rendering is unavailable (GL backend egl): gladLoadGL error\n"
                                    "EGL_BAD_DISPLAY")

    monkeypatch.setattr(offscreen.Offscreen, "__init__", no_gl)
    code, out, err = run(capsys, "render", "--sheath-only", "--dl-mm", "0.5", "--still", str(tmp_path / "s.png"))
    assert code == 1 and out == ""
    assert "EGL_BAD_DISPLAY" in _one_internal_line(err, "RenderError")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("where", ["before", "after"])
def test_debug_shows_the_traceback(capsys, monkeypatch, where):
    from larynx_sim.sim.physics.sheath_sim import SheathSimulator

    def broken(self, displacement, max_steps=0):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(SheathSimulator, "settle", broken)
    argv = ["--debug", "kinematics", "--compare-sim"] if where == "before" else ["kinematics", "--compare-sim",
                                                                               "--debug"]
    code, _, err = run(capsys, *argv)
    lines = err.strip().splitlines()
    assert code == 1 and lines[0].startswith("Traceback") and "in broken" in err
    assert "internal error: ZeroDivisionError: a bug" in lines[-1]


def test_an_unexpected_exception_exits_1_without_a_traceback(capsys, monkeypatch):
    import larynx_sim.analysis.kinematics_report as report

    monkeypatch.setattr(report, "kinematics_report", lambda *a, **k: {}["missing"])
    code, _, err = run(capsys, "kinematics")
    assert code == 1
    assert "KeyError: 'missing'" in _one_internal_line(err, "KeyError")


def test_ctrl_c_is_one_line_and_exit_130(capsys, monkeypatch):
    import larynx_sim.analysis.kinematics_report as report

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(report, "kinematics_report", interrupted)
    assert run(capsys, "kinematics") == (130, "", "larynx-sim kinematics: interrupted\n")


@pytest.mark.parametrize("argv, message", [
    (["coverage", "--configs", "many"], "larynx-sim coverage: error: argument --configs: invalid int value"),
    (["no-such-command"], "larynx-sim: error: argument COMMAND: invalid choice: 'no-such-command'"),
    (["build"], "larynx-sim build: error: the following arguments are required: --out"),
])
def test_a_refused_command_line_is_one_line_with_a_hint(capsys, argv, message):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    out, err = capsys.readouterr()
    assert exc.value.code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith(message) and "--help" in err and "usage" not in err


def test_importing_the_cli_leaves_the_environment_alone():
    code = ("import os; os.environ.pop('MUJOCO_GL', None); before = dict(os.environ); "
            "from larynx_sim.sim.cli import main as cli; cli.build_parser(); "
            "assert dict(os.environ) == before, set(os.environ.items()) ^ set(before.items()); "
            "cli.main(['kinematics']); print(os.environ.get('MUJOCO_GL'))")
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, encoding="utf-8")
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().splitlines()[-1] == "egl"  # main() chose the backend


def test_a_bad_mujoco_gl_is_bad_input_not_our_failure(tmp_path):
    env = {**os.environ, "MUJOCO_GL": "bogus"}
    result = subprocess.run([sys.executable, "-m", "larynx_sim.sim.cli.main", "kinematics", "--compare-sim"],
                            capture_output=True, text=True, env=env, cwd=tmp_path, encoding="utf-8")
    assert result.returncode == 2 and result.stdout == ""
    assert result.stderr.count("\n") == 1 and "MUJOCO_GL: bogus" in result.stderr and "egl" in result.stderr
    assert "internal error" not in result.stderr


def test_the_command_line_starts_without_mujoco_or_plotly():
    code = ("import sys; from larynx_sim.sim.cli.main import build_parser; build_parser(); "
            "print(sorted(m for m in ('mujoco', 'plotly') if m in sys.modules))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, encoding="utf-8")
    assert result.stdout.strip() == "[]"


def test_a_failing_review_page_keeps_the_runs(capsys, tmp_path, monkeypatch, phantom_scenes):
    from larynx_sim.sim.render import coverage_picture
    from larynx_sim.sim.review import page as report

    def broken_page(folder, *args, **kwargs):
        (Path(folder) / "report.html").write_text("half a page", encoding="utf-8")
        raise ValueError("plotly broke")

    monkeypatch.setattr(coverage_picture, "render_coverage_png", _fake_picture)
    monkeypatch.setattr(report, "write_report", broken_page)
    out = tmp_path / "cov"
    code, _, err = run(capsys, *SMALL, "--seed", "1", "--out", str(out))
    assert code == 0
    doc = json.loads((out / "coverage.json").read_text(encoding="utf-8"))
    assert doc["runs"] and doc["pictures"]["report.html"]["written"] is False
    assert "ValueError: plotly broke" in doc["pictures"]["report.html"]["reason"]
    assert not (out / "report.html").exists() and (out / "phantom-1_steerable.ply").exists()
    assert err.count("\n") == 1 and "warning" in err and "report.html" in err


def test_a_fiber_given_twice_is_refused_before_the_work(capsys):
    code, _, err = run(capsys, "coverage", "--anatomy", "phantom-1", "--fiber", "angled:30", "--fiber", "Angled:30.0",
                       "--configs", "200", "--rays", "50")
    assert code == 2 and err.count("\n") == 1 and "--fiber angled:30 is given twice" in err


def test_a_batch_past_the_run_limit_is_refused(capsys):
    fibers = [arg for angle in range(1, 91) for arg in ("--fiber", f"angled:{angle}")]
    code, _, err = run(capsys, "coverage", "--anatomy", "phantom-1", *fibers, "--seeds", "200", "--configs", "200")
    assert code == 2 and "18000 runs is not allowed: at most 10000" in err


def test_version_is_pyprojects_and_written_nowhere_else(capsys):
    """One place for the version: pyproject's [project] version, which `--version` shows
    (through the installed metadata) and provenance.versions() records in every output."""
    import tomllib

    from larynx_sim.models.files.provenance import versions
    from tests.paths import ROOT

    declared = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["version"]
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0 and capsys.readouterr().out.strip() == f"larynx-sim {declared}"
    assert versions()["larynx_sim"] == declared
    sources = [p for top in ("models", "sim", "analysis") for p in (ROOT / top).rglob("*.py")]
    texts = {p: p.read_text(encoding="utf-8") for p in sources}
    assert not [p for p, text in texts.items() if f'"{declared}"' in text or f"'{declared}'" in text]
