"""The bench calibration: the fit recovers a known line, the written calibration makes the
MuJoCo sheath bend like it, bad tables exit 2 with one line and write nothing."""

import json
import math

import numpy as np
import pytest

from larynx_sim.analysis.calibration_fit import LineFit, closure_warnings, fit_line, read_measurements
from larynx_sim.models.errors import ParameterError
from larynx_sim.models.files.atomic_files import RUN_MARKER
from larynx_sim.models.sheath.calibration import load_calibration
from larynx_sim.models.sheath.design import Design
from larynx_sim.models.sheath.kinematics import SheathKinematics
from larynx_sim.sim.cli.main import main
from larynx_sim.sim.physics.sheath_sim import SheathSimulator

SLOPE_DEG_PER_MM, INTERCEPT_DEG, NOISE_DEG = 52.0, 10.0, 0.5
DL_MM = np.round(np.arange(0.0, 1.41, 0.2), 3)


def _bench_csv(path, trials=5, seed=0):
    rng = np.random.default_rng(seed)
    lines = ["trial,dl_mm,phi_deg"]
    for trial in range(1, trials + 1):
        for dl in DL_MM:
            lines.append(f"{trial},{dl},{SLOPE_DEG_PER_MM * dl + INTERCEPT_DEG + rng.normal(0, NOISE_DEG):.4f}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    """(JSON document, output folder) of one `calibrate` run on synthetic bench data."""
    import contextlib
    import io

    folder = tmp_path_factory.mktemp("calibrate")
    csv_path = _bench_csv(folder / "bench.csv")
    out = folder / "out"
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        assert main(["calibrate", str(csv_path), "--out", str(out), "--json"]) == 0
    return json.loads(stdout.getvalue()), out


def test_fit_recovers_a_known_line():
    rng = np.random.default_rng(1)
    dl = np.repeat(DL_MM, 5) * 1e-3
    phi = np.radians(SLOPE_DEG_PER_MM * dl * 1e3 + INTERCEPT_DEG + rng.normal(0, NOISE_DEG, dl.shape))
    fit = fit_line(dl, phi)
    assert math.degrees(fit.slope) * 1e-3 == pytest.approx(SLOPE_DEG_PER_MM, abs=0.5)
    assert math.degrees(fit.intercept) == pytest.approx(INTERCEPT_DEG, abs=0.4)
    assert 0.999 < fit.r2 <= 1.0


def test_report_has_the_fit_statistics_and_predictions(calibrated):
    doc, _ = calibrated
    assert doc["slope_deg_per_mm"] == pytest.approx(SLOPE_DEG_PER_MM, abs=0.5)
    assert doc["intercept_deg"] == pytest.approx(INTERCEPT_DEG, abs=0.4)
    assert doc["rows"] == 5 * len(DL_MM) and doc["trials"] == 5
    rows = doc["displacements"]
    assert [r["dl_mm"] for r in rows] == pytest.approx(list(DL_MM))
    for r in rows:
        assert r["trials"] == 5 and 0.0 < r["std_deg"] < 3 * NOISE_DEG
        assert r["residual_analytic_deg"] == pytest.approx(r["mean_deg"] - r["analytic_deg"], abs=1e-5)
        assert r["residual_mujoco_deg"] == pytest.approx(r["mean_deg"] - r["mujoco_deg"], abs=1e-5)
        assert r["mujoco_deg"] == pytest.approx(r["analytic_deg"], abs=1.0)
    assert rows[0]["analytic_deg"] == 0.0 and rows[0]["residual_analytic_deg"] == pytest.approx(10.0, abs=0.8)


def test_written_calibration_bends_the_mujoco_sheath_like_the_fit(calibrated):
    doc, out = calibrated
    assert sorted(p.name for p in out.iterdir()) == [RUN_MARKER, "calibration.json", "calibration.png",
                                                     "calibration.toml"]
    assert (out / "calibration.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    calibration = load_calibration(out / "calibration.toml")
    assert math.degrees(calibration.slope) * 1e-3 == pytest.approx(doc["slope_deg_per_mm"])
    assert calibration.source == "bench.csv"
    design = Design()
    sheath = SheathSimulator(calibration.apply(design))
    for dl in (0.4e-3, 0.7e-3, 1.0e-3):
        phi = sheath.settle(calibration.model_displacement(dl, design)).bend_angle
        assert math.degrees(phi) == pytest.approx(math.degrees(calibration.angle(dl)), abs=1.0)
    assert [r["calibrated_mujoco_deg"] for r in doc["displacements"][1:6]] == pytest.approx(
        [r["fit_deg"] for r in doc["displacements"][1:6]], abs=1.0)


def test_table_output(tmp_path, capsys):
    csv_path = _bench_csv(tmp_path / "bench.csv", trials=2)
    assert main(["calibrate", str(csv_path), "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    assert "deg/mm" in out and "resid_mujoco" in out and "calibration.toml" in out


@pytest.mark.parametrize("text, match", [
    ("trial,dl_mm\n1,0.2\n", "missing column 'phi_deg'"),
    ("trial,dl_mm,phi_deg\n1,0.2,12\n1,abc,13\n", "row 2 (line 3): dl_mm = 'abc' is not a number"),
    ("trial,dl_mm,phi_deg\n1,0.2,12\n1,0.4,nan\n", "row 2 (line 3): phi_deg = 'nan'"),
    ("trial,dl_mm,phi_deg\n1,0.2,12\n1,-0.1,13\n", "row 2 (line 3): dl_mm = -0.1 is not allowed: must be >= 0"),
    ("trial,dl_mm,phi_deg\n1,0.2,12\n1,2.5,130\n", "dl_mm = 2.5 is not allowed: past full closure"),
    ("trial,dl_mm,phi_deg\n1,0.2,12\n2,0.2,13\n", "at least 2 distinct displacements"),
    ("trial,dl_mm,phi_deg\n1,0.2,12\n1,0.4,\n", "row 2 (line 3): phi_deg is empty"),
    ("trial,dl_mm,phi_deg\n1,0.2,40\n1,0.4,20\n", "must grow"),
    ("trial,dl_mm,phi_deg\n1,0.2,12\n1,0.4,1e300\n",
     "row 2 (line 3): phi_deg = 1e300 is not allowed: must be in [0, 180)"),
    ("trial,dl_mm,phi_deg\n1,0.2,12\n1,0.4,600\n", "phi_deg = 600 is not allowed"),
    ("trial,dl_mm,phi_deg\n1,0.2,-45\n1,0.4,12\n", "phi_deg = -45 is not allowed"),
    ("trial,dl_mm,phi_deg\n1,0.2,12\n1,0.4,180\n", "phi_deg = 180 is not allowed"),
    ("", "is empty"),
])
def test_bad_tables_exit_2_and_write_nothing(tmp_path, capsys, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    assert main(["calibrate", str(path), "--out", str(out)]) == 2
    stdout, err = capsys.readouterr()
    assert stdout == "" and len(err.strip().splitlines()) == 1 and match in err
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv"]


def test_missing_table_exits_2(tmp_path, capsys):
    assert main(["calibrate", str(tmp_path / "none.csv"), "--out", str(tmp_path / "o")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_closure_check_follows_the_design(tmp_path):
    path = tmp_path / "m.csv"
    path.write_text("trial,dl_mm,phi_deg\n1,0.0,0\n1,1.9,100\n", encoding="utf-8")
    with pytest.raises(ParameterError, match="past full closure"):
        read_measurements(path, Design())
    taller = Design().with_sheath(notch_height=0.25e-3)  # closes later
    assert read_measurements(path, taller).displacement[-1] == pytest.approx(1.9e-3)


def test_a_slope_past_closure_is_warned_about():
    kin = SheathKinematics(Design().sheath)
    nominal = LineFit(slope=1.0 / kin.moment_arm, intercept=0.0, r2=1.0)  # reaches phi_max at closure
    assert closure_warnings(nominal, kin) == []
    steep = LineFit(slope=1.5 / kin.moment_arm, intercept=0.0, r2=1.0)
    (warning,) = closure_warnings(steep, kin)
    assert "past the design's full bend of 107.2 deg" in warning and "160.7 deg" in warning
