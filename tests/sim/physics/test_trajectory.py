import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from larynx_sim.models.endoscope.configuration_space import Q
from larynx_sim.models.errors import InputFileError, ParameterError
from larynx_sim.sim.physics.controller import Controller
from larynx_sim.sim.physics.trajectory import (
    frame_times,
    load_trajectory,
    play,
    shipped_trajectories,
    trajectory_from_csv,
    trajectory_from_toml,
)
from larynx_sim.sim.scene.rays import EmbreeRayEngine

TOML = """\
[trajectory]
description = "two segments"

[[keyframe]]
t_s = 0.0
tendon_mm = 0.0
fiber_roll_deg = 0.0

[[keyframe]]
t_s = 2.0
tendon_mm = 1.0
fiber_advance_mm = 4.0

[[keyframe]]
t_s = 3.0
tendon_mm = 0.5
fiber_roll_deg = 90.0
"""

CSV = """\
# same keyframes as TOML
t_s,tendon_mm,fiber_roll_deg,fiber_advance_mm
0,0,0,
2,1,,4
3,0.5,90,
"""

START = np.array([10.0, 0.1, 5e-3, 0.2e-3, 0.3, -2e-3])


def test_toml_and_csv_read_the_same_keyframes():
    a, b = trajectory_from_toml(TOML), trajectory_from_csv(CSV)
    np.testing.assert_array_equal(a.times, [0.0, 2.0, 3.0])
    np.testing.assert_array_equal(np.isnan(a.values), np.isnan(b.values))
    np.testing.assert_allclose(np.nan_to_num(a.values), np.nan_to_num(b.values), rtol=1e-15)
    assert a.description == "two segments" and a.duration == 3.0


def test_piecewise_linear_targets_in_si():
    traj = trajectory_from_toml(TOML)
    q = traj.targets(1.0, START)
    np.testing.assert_allclose(q[Q.ENDOSCOPE], START[Q.ENDOSCOPE])  # never given: hold the start
    assert q[Q.TENDON] == pytest.approx(0.5e-3)  # 0 -> 1 mm over 2 s
    # fiber roll: knots at 0 and 3 s only (left out at 2 s)
    assert q[Q.FIBER_ROLL] == pytest.approx(math.radians(30.0))
    # fiber advance: not in the first keyframe, so it starts from the start value
    assert q[Q.FIBER_ADVANCE] == pytest.approx(-2e-3 + 0.5 * (4e-3 + 2e-3))
    q = traj.targets(2.5, START)
    assert q[Q.TENDON] == pytest.approx(0.75e-3) and q[Q.FIBER_ADVANCE] == pytest.approx(4e-3)
    q = traj.targets(7.0, START)  # past the end everything holds
    assert q[Q.TENDON] == pytest.approx(0.5e-3) and q[Q.FIBER_ROLL] == pytest.approx(math.pi / 2)
    assert q[Q.FIBER_ADVANCE] == pytest.approx(4e-3)


@pytest.mark.parametrize("text, words", [
    ("t_s,tendon_mm\n0,0\n2,1\n1,0\n", ["keyframe 3", "t_s = 1", "increase"]),
    ("t_s,tendon_mm\n0,0\n1,nan\n", ["keyframe 2", "tendon_mm = nan", "finite"]),
    ("t_s,tendon_mm\n0,0\n1,inf\n", ["keyframe 2", "tendon_mm = inf"]),
    ("t_s,tendon_mm\n0.5,0\n", ["t_s = 0.5", "first keyframe must be at 0"]),
    ("t_s,bend_deg\n0,0\n", ["unknown column 'bend_deg'", "tendon_mm"]),
    ("t_s,tendon_mm\n0,abc\n", ["keyframe 1", "tendon_mm = 'abc'", "finite number"]),
    ("# moves\nt_s,tendon_mm\n0,0\n\n1\n", ["scan.csv: row 2 (line 5)", "1 cells"]),
    ("tendon_mm\n1\n", ["missing column 't_s'"]),
    ("t_s,tendon_mm\n0,0\n,1\n", ["row 2 (line 3)", "t_s is empty"]),
    ("t_s,tendon_mm,tendon_mm\n0,0,1\n", ["twice"]),
    ("t_s,tendon_mm\n# only a comment\n", ["no data rows"]),
])
def test_bad_csv_is_refused_with_row_and_key(text, words):
    with pytest.raises(ParameterError) as exc:
        trajectory_from_csv(text, source="scan.csv")
    for word in words:
        assert word in str(exc.value)


def test_csv_comments_blank_lines_and_a_bom_are_skipped():
    text = "\ufeff# head\n\n t_s , tendon_mm ,fiber_roll_deg\n# a keyframe follows\n0, 0,\n\n2,1.5, 45\n"
    traj = trajectory_from_csv(text, source="scan.csv")
    assert traj.rows == (1, 2) and traj.times.tolist() == [0.0, 2.0]
    assert traj.values[1, Q.TENDON] == 1.5e-3 and traj.values[1, Q.FIBER_ROLL] == math.radians(45.0)
    assert np.isnan(traj.values[0, Q.FIBER_ROLL]) and np.isnan(traj.values[:, Q.ENDOSCOPE]).all()
    with pytest.raises(InputFileError, match="trajectory 'scan.csv' is empty"):
        trajectory_from_csv("# nothing\n\n", source="scan.csv")


def test_an_infinite_value_is_named_in_file_units():
    from larynx_sim.sim.physics.trajectory import Trajectory

    values = np.zeros((1, 6))
    values[0, Q.FIBER_ROLL] = -math.inf
    with pytest.raises(ParameterError, match=r"^<trajectory> keyframe 1: fiber_roll_deg = -inf is not allowed"):
        Trajectory(times=np.zeros(1), values=values)


def test_bad_toml_is_refused():
    with pytest.raises(ParameterError, match="keyframe 2: t_s is missing"):
        trajectory_from_toml("[[keyframe]]\nt_s = 0.0\n[[keyframe]]\ntendon_mm = 1.0\n")
    with pytest.raises(ParameterError, match="unknown table"):
        trajectory_from_toml("[keyframes]\nt_s = 0.0\n")
    with pytest.raises(InputFileError, match="not valid TOML"):
        trajectory_from_toml("[[keyframe]\n")
    with pytest.raises(ParameterError, match="tendon_mm = True"):
        trajectory_from_toml("[[keyframe]]\nt_s = 0.0\ntendon_mm = true\n")


def test_values_outside_the_configuration_box_are_named(phantom_scenes):
    box = Controller(phantom_scenes["steerable"]).box
    traj = trajectory_from_csv("t_s,fiber_advance_mm,tendon_mm\n0,0,0\n1.5,4,1.9\n", source="scan.csv")
    with pytest.raises(ParameterError) as exc:
        traj.check(box)
    assert str(exc.value) == ("scan.csv keyframe 2 (t_s = 1.5): tendon_mm = 1.9 is not allowed: must be in "
                              "[0, 1.71297] mm")


def test_shipped_scan_loads_by_name_and_by_path(tmp_path):
    assert "phantom-scan" in shipped_trajectories()
    traj = load_trajectory("phantom-scan")
    assert traj.name == "phantom-scan" and traj.duration == pytest.approx(10.0)
    assert not np.isnan(traj.values[0]).any()  # the first keyframe pins every degree of freedom
    path = tmp_path / "mine.csv"
    path.write_text(CSV, encoding="utf-8")
    assert load_trajectory(path).times.tolist() == [0.0, 2.0, 3.0]
    with pytest.raises(InputFileError, match="does not exist"):
        load_trajectory(tmp_path / "missing.toml")
    with pytest.raises(InputFileError, match="phantom-scan"):
        load_trajectory("phantom-scna")


def test_frame_times():
    traj = trajectory_from_toml(TOML)
    times = frame_times(traj, 4)
    assert len(times) == 13 and times[0] == 0.0 and times[-1] == pytest.approx(3.0)
    assert frame_times(traj, 0.4).tolist() == [0.0, 2.5]
    for fps in (0, -1, math.nan, math.inf):
        with pytest.raises(ParameterError, match="fps"):
            frame_times(traj, fps)


def test_play_refuses_before_stepping(phantom_scenes):
    built = phantom_scenes["steerable"]
    data = built.new_data()
    bad = trajectory_from_csv("t_s,endoscope_advance_mm\n0,0\n1,30\n", source="bad.csv")
    with pytest.raises(ParameterError, match="endoscope_advance_mm = 30"):
        next(play(built, bad, fps=10, data=data))
    assert data.time == 0.0


@pytest.fixture(scope="module")
def scan(phantom_scenes):
    """phantom-scan played on phantom-1 at 4 frames/s: per frame the time, tip position,
    nearest scored region, laser-axis region within 3 mm and the deepest instrument contact."""
    built = phantom_scenes["steerable"]
    model, anatomy = built.model, built.anatomy
    tip = model.site("instrument/fiber_tip").id
    mine = np.array([model.body(model.geom_bodyid[g]).name.startswith("instrument/") for g in range(model.ngeom)])
    faces = anatomy.scored.vertices[anatomy.scored.faces].mean(axis=1)
    tree, rays = cKDTree(faces), EmbreeRayEngine(anatomy.scored)
    frames, objects = [], set()
    for t, data in play(built, load_trajectory("phantom-scan"), fps=4):
        objects.add(id(data))
        p, axis = data.site_xpos[tip].copy(), data.site_xmat[tip].reshape(3, 3)[:, 2].copy()
        hit = rays.first_hits(p[None], axis[None], 3e-3).face[0]
        depth = min([-data.contact[i].dist for i in range(data.ncon)
                     if mine[data.contact[i].geom[0]] or mine[data.contact[i].geom[1]]], default=0.0)
        frames.append({"t": t, "tip": p, "near": anatomy.region_names[anatomy.scored_regions[tree.query(p)[1]]],
                       "beam": anatomy.region_names[anatomy.scored_regions[hit]] if hit >= 0 else None,
                       "depth": depth, "finite": bool(np.all(np.isfinite(data.qpos)))})
    return frames, objects


def test_scan_yields_every_frame_with_the_live_data(scan):
    frames, objects = scan
    assert [f["t"] for f in frames] == pytest.approx(np.arange(41) / 4)
    assert len(objects) == 1  # one MjData, documented: copy what you keep
    assert all(f["finite"] for f in frames)


def test_scan_goes_from_the_ventricle_to_beneath_the_fold(scan):
    frames, _ = scan
    in_ventricle = [f for f in frames if f["near"] == "ventricles" and f["beam"] == "ventricles"]
    assert len(in_ventricle) >= 4 and all(f["tip"][2] > 1e-3 for f in in_ventricle)  # above the true folds
    last = frames[-1]
    assert last["tip"][2] < -3e-3 and last["near"] == "vocal_folds_inferior"
    assert in_ventricle[0]["t"] < last["t"]


def test_scan_touches_the_tissue_no_more_than_lightly(scan):
    frames, _ = scan
    assert max(f["depth"] for f in frames) < 0.2e-3



def test_a_degree_of_freedom_the_instrument_lacks_is_ignored(phantom_scenes):
    """phantom-scan bends the tendon; the traditional fiber has none (box [0, 0]): it plays,
    and its tendon target stays 0 while the other keyframes still drive it."""
    from larynx_sim.sim.physics.controller import Controller
    from larynx_sim.sim.physics.trajectory import load_trajectory, play

    built = phantom_scenes["traditional"]
    controller = Controller(built)
    trajectory = load_trajectory("phantom-scan")
    last = None
    for t, data in play(built, trajectory, fps=2, controller=controller):
        last = t
        assert controller.setpoint[Q.TENDON] == 0.0
    assert last == pytest.approx(trajectory.duration)
    assert controller.setpoint[Q.ENDOSCOPE_ADVANCE] > 5e-3  # the scope advance keyframes still apply


def test_a_trajectory_longer_than_an_hour_is_refused_before_any_work():
    with pytest.raises(ParameterError, match=r"t_s = 1e\+12 is not allowed: a trajectory lasts at most 3600 s"):
        trajectory_from_csv("t_s,tendon_mm\n0,0\n1e12,1\n", "long.csv")
    assert trajectory_from_csv("t_s,tendon_mm\n0,0\n3600,1\n", "hour.csv").duration == 3600.0
