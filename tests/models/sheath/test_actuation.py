import json
import math

import numpy as np
import pytest

from larynx_sim.models import __version__ as larynx_sim_version
from larynx_sim.models.errors import ParameterError
from larynx_sim.models.sheath.actuation import ActuationUnit
from larynx_sim.models.sheath.design import SheathDesign
from larynx_sim.models.sheath.kinematics import SheathKinematics
from larynx_sim.sim.cli.main import main

UNIT = ActuationUnit()


def run(capsys, *argv):
    code = main(["actuate", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_known_transmission_values():
    turns = UNIT.motor_turns(dl=0.0, advance=17.0e-3, roll=0.0)
    assert turns.translation == pytest.approx(10.625, abs=1e-12)  # 17 mm / 1.60 mm per turn
    # 7 motor turns per 4 collet turns: one sheath turn takes 1.75 motor turns.
    assert UNIT.motor_turns(0.0, 0.0, 2.0 * math.pi).rotation == pytest.approx(1.75, abs=1e-12)
    assert UNIT.motor_turns(0.0, 0.0, 4 * 2.0 * math.pi).rotation == pytest.approx(7.0, abs=1e-12)
    # bobbin 2 mm: one turn winds 4 pi mm of tendon
    assert UNIT.motor_turns(1e-3, 0.0, 0.0).bending == pytest.approx(1.0 / (4.0 * math.pi), rel=1e-12)
    assert ActuationUnit(bobbin_radius=1e-3).motor_turns(1e-3, 0, 0).bending == pytest.approx(1 / (2 * math.pi))


def test_turns_and_joints_round_trip():
    rng = np.random.default_rng(3)
    full = UNIT.tendon_travel
    for dl, advance, roll in zip(rng.uniform(0, full, 20), rng.uniform(0, 17e-3, 20), rng.uniform(-30, 30, 20)):
        turns = UNIT.motor_turns(dl, advance, roll)
        back = UNIT.joints_from_turns(turns.translation, turns.rotation, turns.bending)
        assert (back.tendon, back.advance, back.roll) == pytest.approx((dl, advance, roll), rel=1e-12, abs=1e-15)


def test_joint_rates_follow_the_motor_speeds():
    rates = UNIT.joint_rates()
    assert rates.advance == pytest.approx(2.0 * 1.60e-3)
    assert math.degrees(rates.roll) == pytest.approx(2.0 * 4.0 / 7.0 * 360.0)
    assert rates.tendon == pytest.approx(2.0 * math.pi * 2.0e-3 * 2.0)
    slow = ActuationUnit(translation_speed=0.5, rotation_speed=1.0, bending_speed=0.25).joint_rates()
    assert (slow.advance, slow.roll, slow.tendon) == pytest.approx(
        (rates.advance / 4, rates.roll / 2, rates.tendon / 8))


def test_full_closure_is_the_tendon_limit_of_the_design():
    assert UNIT.tendon_travel == pytest.approx(SheathKinematics(SheathDesign()).tendon_full_closure)
    other = SheathDesign(n_notches=6, notch_height=0.25e-3, notch_spacing=1.0e-3)
    assert ActuationUnit(sheath=other).tendon_travel == pytest.approx(SheathKinematics(other).tendon_full_closure)
    assert UNIT.motor_turns(UNIT.tendon_travel, 17e-3, 0.0).bending > 0  # the limits themselves are allowed


@pytest.mark.parametrize("dl, advance, roll, words", [
    (0.0, 17.01e-3, 0.0, ["advance = 17.01 mm", "[0, 17] mm"]),
    (0.0, -0.1e-3, 0.0, ["advance = -0.1 mm"]),
    (1.8e-3, 0.0, 0.0, ["tendon displacement = 1.8 mm", "1.71297", "full closure"]),
    (-1e-4, 0.0, 0.0, ["tendon displacement = -0.1 mm"]),
    (math.nan, 0.0, 0.0, ["tendon displacement", "finite"]),
    (0.0, 0.0, math.inf, ["roll", "finite"]),
])
def test_commands_past_a_mechanical_limit_are_refused(dl, advance, roll, words):
    with pytest.raises(ParameterError) as exc:
        UNIT.motor_turns(dl, advance, roll)
    for word in words:
        assert word in str(exc.value)


def test_turns_past_a_limit_are_refused():
    with pytest.raises(ParameterError, match="translation motor turns = 10.7 turns"):
        UNIT.joints_from_turns(10.7, 0.0, 0.0)
    with pytest.raises(ParameterError, match="bending motor turns"):
        UNIT.joints_from_turns(0.0, 0.0, UNIT.tendon_travel / (4 * math.pi * 1e-3) * 1.01)
    assert UNIT.joints_from_turns(0.0, -12.5, 0.0).roll == pytest.approx(-12.5 * 4 / 7 * 2 * math.pi)


@pytest.mark.parametrize("field, value", [("bobbin_radius", 0.0), ("lead", -1e-3), ("bending_speed", math.nan),
                                          ("gear_ratio", math.inf), ("bobbin_radius", 1e-323),
                                          ("lead", 1.0), ("rotation_speed", 1e9)])
def test_bad_unit_parameters_are_refused(field, value):
    with pytest.raises(ParameterError, match=f"actuation {field}"):
        ActuationUnit(**{field: value})


def test_cli_prints_the_turns_as_json(capsys):
    code, out, _ = run(capsys, "--advance-mm", "17", "--roll-deg", "360", "--dl-mm", "1", "--json")
    assert code == 0
    doc = json.loads(out)
    assert doc["translation_motor_turns"] == pytest.approx(10.625)
    assert doc["rotation_motor_turns"] == pytest.approx(1.75)
    assert doc["bending_motor_turns"] == pytest.approx(1.0 / (4.0 * math.pi))
    assert doc["max_rates"]["advance_mm_per_s"] == pytest.approx(3.2)
    assert doc["versions"]["larynx_sim"] == larynx_sim_version


def test_cli_inverse_and_bobbin_option(capsys):
    code, out, _ = run(capsys, "--from-turns", "--translation-turns", "5", "--rotation-turns", "7",
                       "--bending-turns", "0.1", "--bobbin-radius-mm", "1.5", "--json")
    assert code == 0
    doc = json.loads(out)
    assert doc["advance_mm"] == pytest.approx(8.0)
    assert doc["roll_deg"] == pytest.approx(4 * 360.0)
    assert doc["dl_mm"] == pytest.approx(0.1 * 2 * math.pi * 1.5)
    code, out, _ = run(capsys, "--dl-mm", "0.5")
    assert code == 0 and "bending motor" in out and f"{0.5 / (4 * math.pi):.4f}" in out


def test_cli_design_sets_the_tendon_limit(capsys, second_design_file):
    """The second design closes at 1.352 mm, before the paper's 1.713 mm."""
    full = SheathKinematics(SheathDesign(n_notches=6, notch_height=0.25e-3, notch_spacing=1.0e-3)).tendon_full_closure
    code, out, _ = run(capsys, "--design", str(second_design_file), "--dl-mm", "1.35", "--json")
    assert code == 0 and json.loads(out)["unit"]["tendon_full_closure_mm"] == pytest.approx(full * 1e3)
    code, _, err = run(capsys, "--design", str(second_design_file), "--dl-mm", "1.5")
    assert code == 2 and "[0, 1.35235] mm" in err
    assert run(capsys, "--dl-mm", "1.5")[0] == 0


@pytest.mark.parametrize("argv, words", [
    (["--advance-mm", "17.5"], ["advance = 17.5 mm", "[0, 17] mm"]),
    (["--dl-mm", "nan"], ["tendon displacement", "finite"]),
    (["--roll-deg", "nan"], ["roll", "finite"]),
    (["--dl-mm", "2"], ["tendon displacement = 2 mm"]),
    (["--from-turns", "--translation-turns", "11"], ["translation motor turns = 11 turns"]),
    (["--from-turns", "--dl-mm", "1"], ["--dl-mm", "with --from-turns"]),
    (["--rotation-turns", "1"], ["--rotation-turns", "without --from-turns"]),
    (["--bobbin-radius-mm", "nan"], ["--bobbin-radius-mm"]),
    (["--bobbin-radius-mm", "1e-320", "--json"], ["--bobbin-radius-mm", "[0.1, 50] mm"]),
    (["--bobbin-radius-mm", "1e9"], ["--bobbin-radius-mm", "[0.1, 50] mm"]),
])
def test_cli_refuses_bad_values_with_one_line_and_exit_2(capsys, argv, words):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("larynx-sim actuate: error:")
    for word in words:
        assert word in err
