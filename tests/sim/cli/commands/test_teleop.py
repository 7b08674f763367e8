import math

import numpy as np
import pytest

from larynx_sim.sim.cli.commands.teleop import HOME_KEY, KEY_MAP, apply_key, format_key_map
from larynx_sim.sim.cli.main import main

LOWER = np.array([-40.0, -math.radians(100), 0.0, 0.0, -2 * math.pi, -13e-3])
UPPER = np.array([40.0, math.radians(100), 20e-3, 1.713e-3, 2 * math.pi, 20e-3])
MIDDLE = 0.5 * (LOWER + UPPER)
START = np.zeros(6)


def test_glfw_codes_are_the_keys_they_say():
    glfw = pytest.importorskip("glfw")
    names = {"Up": "UP", "Down": "DOWN", "Left": "LEFT", "Right": "RIGHT", "Page Up": "PAGE_UP",
             "Page Down": "PAGE_DOWN", "Home": "HOME", "End": "END", "Insert": "INSERT", "Delete": "DELETE",
             "F8": "F8", "F9": "F9"}
    for binding in KEY_MAP:
        assert binding.code == getattr(glfw, f"KEY_{names[binding.label]}")
    assert HOME_KEY[0] == glfw.KEY_SPACE


def test_every_degree_of_freedom_has_a_plus_and_a_minus_key():
    assert len({b.code for b in KEY_MAP}) == len(KEY_MAP) == 12
    for index in range(6):
        steps = sorted(b.step for b in KEY_MAP if b.index == index)
        assert len(steps) == 2 and steps[0] == -steps[1] < 0


@pytest.mark.parametrize("binding", KEY_MAP, ids=[b.label for b in KEY_MAP])
def test_a_key_moves_only_its_own_component_by_its_step(binding):
    new = apply_key(binding.code, MIDDLE, LOWER, UPPER, START)
    change = new - MIDDLE
    assert change[binding.index] == pytest.approx(binding.step, rel=1e-9)
    assert np.count_nonzero(change) == 1


def test_known_steps():
    by_label = {b.label: b for b in KEY_MAP}
    assert by_label["Up"].index == 3 and by_label["Up"].step == pytest.approx(0.1e-3)
    assert by_label["Page Up"].index == 5 and by_label["Page Up"].step == pytest.approx(0.5e-3)
    assert by_label["Left"].index == 4 and by_label["Left"].step == pytest.approx(-math.radians(10))


def test_keys_stop_at_the_box_and_space_goes_home():
    up = next(b for b in KEY_MAP if b.label == "Up")
    at_top = MIDDLE.copy()
    at_top[3] = UPPER[3] - 0.05e-3
    assert apply_key(up.code, at_top, LOWER, UPPER, START)[3] == UPPER[3]
    down = next(b for b in KEY_MAP if b.label == "Down")
    assert apply_key(down.code, START, LOWER, UPPER, START)[3] == 0.0
    np.testing.assert_array_equal(apply_key(HOME_KEY[0], MIDDLE, LOWER, UPPER, START), START)
    assert apply_key(ord("A"), MIDDLE, LOWER, UPPER, START) is None  # the viewer's own shortcut


def test_print_keys_needs_no_display(capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["teleop", "--print-keys"]) == 0
    out = capsys.readouterr().out
    assert out.strip() == format_key_map()
    for binding in KEY_MAP:
        assert binding.label in out and binding.shown in out


def test_no_display_is_one_line_and_exit_2(capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    assert main(["teleop"]) == 2
    out, err = capsys.readouterr()
    assert "Page Up" in out  # the key map is printed on start
    assert err.count("\n") == 1 and "needs a display" in err and "Traceback" not in err


def test_missing_calibration_is_refused_before_building(capsys, monkeypatch, tmp_path):
    monkeypatch.setenv("DISPLAY", ":99")
    assert main(["teleop", "--calibration", str(tmp_path / "none.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "does not exist" in err
