"""`larynx-sim reach`: the phantom-1 targets of issue 15 (a ventricle and the underside of
a vocal fold reached by the steerable sheath, not by the straight fiber; a supraglottic
target reached by all), targets from points, regions and face files, refusals (one line,
exit 2), and the same seed giving the same JSON."""

import json

import numpy as np
import pytest

from larynx_sim.models.anatomy.phantom import build_phantom
from larynx_sim.models.endoscope.configuration_space import Q
from larynx_sim.models.endoscope.instrument_choice import parse_instrument
from larynx_sim.models.errors import InputFileError, ParameterError
from larynx_sim.models.planning.reach_target import (
    target_from_file,
    target_from_point,
    target_from_region,
)
from larynx_sim.models.sheath.actuation import ActuationUnit
from larynx_sim.sim.cli.main import main
from larynx_sim.sim.planning.reach import BodyScene, ReachParams, best_motor_turns, reach_instrument
from larynx_sim.sim.scene.builder import SceneDescription

# Phantom-1, left side (x lateral), mesh frame mm; read off the phantom's lateral profile.
VENTRICLE = (7.6, 0.1, 1.3)  # floor of the left ventricle, under the false fold's overhang
UNDERSIDE = (4.28, 0.0, -1.6)  # medial-inferior face of the left true fold, 1.6 mm below its edge
SUPRAGLOTTIS = (8.0, 0.0, 13.5)  # lateral wall of the vestibule
PARAMS = ReachParams(configs=1000, seed=0)  # small, and decisive on these targets


@pytest.fixture(scope="module")
def phantom():
    return build_phantom("phantom-1")


@pytest.fixture(scope="module")
def bodies(_private_cache):
    return {body: BodyScene(SceneDescription(anatomy="phantom-1", instrument=body), PARAMS)
            for body in ("traditional", "steerable")}


def _reach(bodies, phantom, point, radius_mm, name):
    instrument = parse_instrument(name)
    target = target_from_point(phantom.scored, point, radius_mm)
    return reach_instrument(bodies[instrument.body], target, instrument, PARAMS)


def test_targets_lie_in_the_regions_they_are_named_for(phantom):
    for point, region in ((VENTRICLE, "ventricles"), (UNDERSIDE, "vocal_folds_inferior"),
                          (SUPRAGLOTTIS, "supraglottis")):
        target = target_from_point(phantom.scored, point, 1.0)
        labels = phantom.scored_regions[target.faces]
        assert np.all(np.asarray(phantom.region_names)[labels] == region)
        assert 2.0 < target.area(phantom.scored) * 1e6 < 3.5  # about pi (1 mm)^2, a curved patch


def test_ventricle_is_reached_by_the_steerable_sheath_not_the_straight_fiber(bodies, phantom):
    steerable = _reach(bodies, phantom, VENTRICLE, 1.0, "steerable")
    straight = _reach(bodies, phantom, VENTRICLE, 1.0, "traditional")
    assert steerable.reachable and steerable.fraction_seen > 0.5
    assert not straight.reachable and straight.fraction_seen < 0.1
    best = steerable.best
    assert 0.0 < best.score <= 1.0 and best.q[Q.TENDON] > 0.0  # it bends to get there
    assert np.linalg.norm(best.spot * 1e3 - VENTRICLE) < 1.5


def test_underside_of_the_vocal_fold_is_reached_by_the_steerable_sheath_only(bodies, phantom):
    steerable = _reach(bodies, phantom, UNDERSIDE, 1.0, "steerable")
    straight = _reach(bodies, phantom, UNDERSIDE, 1.0, "traditional")
    assert steerable.reachable and steerable.fraction_seen > 0.05
    # The straight fiber's cone touches it (lased) but never while the camera sees the spot.
    assert not straight.reachable and straight.fraction_seen == 0.0 and straight.fraction_lased > 0.0


def test_supraglottis_is_reached_by_every_instrument(bodies, phantom):
    for name in ("traditional", "angled:30", "steerable"):
        result = _reach(bodies, phantom, SUPRAGLOTTIS, 1.5, name)
        assert result.reachable and result.fraction_seen > 0.8, name
        assert np.degrees(result.best.off_centre) <= 42.5  # in the camera's view


def test_clearance_is_the_distance_from_the_hulls_and_minus_the_penetration(bodies):
    body = bodies["steerable"]
    q = body.box.denormalize(np.random.default_rng(0).random((200, 6)))
    depth = body.built.configurator.penetrations(body.built.new_data(), q)
    clearance = body.clearance(q)
    touching = depth > 0.0
    assert 50 < touching.sum() < 200
    assert np.allclose(clearance[touching], -depth[touching], atol=2e-6)
    assert np.all((clearance[~touching] >= 0.0) & (clearance[~touching] <= 2e-3))
    sampled = body.clearance(body.samples.q[:200])  # valid strict configurations touch nothing
    assert sampled.min() > 0.0 and np.count_nonzero(sampled < 2e-3) > 0


def test_rays_meet_the_whole_tissue_and_find_the_scored_crop_on_it(phantom):
    from dataclasses import replace

    from larynx_sim.models.anatomy.surfaces import TriangleMesh
    from larynx_sim.sim.planning.reach import _ray_surface

    tissue = phantom.tissue
    crop = np.flatnonzero(np.arange(len(tissue.faces)) % 3 == 0)[::-1]  # any order
    cropped = replace(phantom, scored=TriangleMesh(tissue.vertices, tissue.faces[crop]))
    surface, index = _ray_surface(cropped)
    assert surface is tissue and np.array_equal(index, crop)
    moved = replace(phantom, scored=TriangleMesh(tissue.vertices + 1e-4, tissue.faces[crop]))
    surface, index = _ray_surface(moved)  # not a crop of the tissue: the scored surface alone
    assert surface is moved.scored and np.array_equal(index, np.arange(len(crop)))


def test_best_motor_turns_follow_the_actuation_unit(bodies):
    body = bodies["steerable"]
    q = body.samples.q[0].copy()
    turns = best_motor_turns(q, body.built.description.design, body.box)
    unit = ActuationUnit()
    assert turns["bending"] == pytest.approx(q[Q.TENDON] / (2 * np.pi * unit.bobbin_radius), abs=1e-6)
    assert turns["rotation"] == pytest.approx(q[Q.FIBER_ROLL] / (2 * np.pi) * 7 / 4, abs=1e-6)
    carriage = q[Q.FIBER_ADVANCE] - body.box.lower[Q.FIBER_ADVANCE]
    assert turns["translation"] == pytest.approx(carriage / 1.6e-3, abs=1e-6)
    assert turns["within_travel"] == (carriage <= 17e-3)


def test_point_target_keeps_to_one_side_of_a_fold(phantom):
    # At the true fold's free edge a 3 mm ball also holds faces of the fold's upper surface
    # and of the wall across the glottis; only those connected to the point's own face count.
    target = target_from_point(phantom.scored, (4.07, 0.0, 0.02), 3.0)
    centroids = phantom.scored.vertices[phantom.scored.faces[target.faces]].mean(axis=1)
    assert np.all(centroids[:, 0] > 0.0)  # none from the right fold, 8 mm away across the slit
    assert target.spec["off_surface_mm"] < 0.05


def test_region_and_face_files_select_the_same_faces(phantom, tmp_path):
    import trimesh

    region = target_from_region(phantom, "ventricles")
    assert len(region.faces) == np.count_nonzero(phantom.scored_regions == phantom.region_names.index("ventricles"))
    patch = target_from_point(phantom.scored, VENTRICLE, 1.0)
    csv_path = tmp_path / "faces.csv"
    csv_path.write_text("face,note\n" + "".join(f"{f},x\n" for f in patch.faces[::-1]), encoding="utf-8")
    assert np.array_equal(target_from_file(phantom.scored, csv_path).faces, patch.faces)
    ply_path = tmp_path / "faces.ply"
    sub = trimesh.Trimesh(phantom.scored.vertices * 1e3, phantom.scored.faces[patch.faces], process=False)
    sub.export(ply_path)
    assert np.array_equal(target_from_file(phantom.scored, ply_path).faces, patch.faces)
    moved = trimesh.Trimesh(phantom.scored.vertices * 1e3 + 0.5, phantom.scored.faces[patch.faces], process=False)
    moved.export(ply_path)
    with pytest.raises(ParameterError, match="match no face"):
        target_from_file(phantom.scored, ply_path)
    csv_path.write_text("face\n", encoding="utf-8")
    with pytest.raises(ParameterError, match="selection is empty"):
        target_from_file(phantom.scored, csv_path)
    csv_path.write_text("index\n3\n", encoding="utf-8")
    with pytest.raises(InputFileError, match="'face' column"):
        target_from_file(phantom.scored, csv_path)


@pytest.mark.parametrize("flags, message", [
    (["--target-mm", "0,0,12", "--radius-mm", "1"], "off the scored surface: about 7.56 mm from it"),
    (["--target-mm", "9.5,0,13.5", "--radius-mm", "1"], "off the scored surface: 1.5"),
    (["--target-mm", "nan,0,1", "--radius-mm", "1"], "three finite numbers"),
    (["--target-mm", "7.6,0.1,1.3", "--radius-mm", "0"], "--radius-mm 0.0 is not allowed"),
    (["--target-mm", "7.6,0.1,1.3", "--radius-mm", "-2"], "--radius-mm -2.0 is not allowed"),
    (["--target-mm", "7.6,0.1,1.3", "--radius-mm", "500"], "must be in (0, 20] mm"),
    (["--target-mm", "7.6,0.1,1.3", "--radius-mm", "nan"], "--radius-mm nan is not allowed"),
    (["--target-mm", "7.6,0.1,1.3"], "needs --radius-mm"),
    (["--region", "epiglottis"], "known: supraglottis, false_folds, ventricles"),
    (["--region", "ventricles", "--configs", "10"], "--configs 10 is not allowed"),
    (["--region", "ventricles", "--instrument", "angled:120"], "(0, 90]"),
    (["--region", "ventricles", "--instrument", "steerable", "--instrument", "steerable"], "given twice"),
    (["--region", "ventricles", "--radius-mm", "2"], "--radius-mm goes with --target-mm only"),
])
def test_bad_targets_and_flags_are_refused_in_one_line(flags, message, capsys, tmp_path):
    assert _exit_code(["reach", *flags, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and message in err
    assert not (tmp_path / "out").exists()


def _exit_code(argv) -> int:
    """main's exit code, argparse's refusals (SystemExit) included."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def test_empty_selection_and_region_on_a_scan_without_regions_are_refused(capsys, tmp_path):
    empty = tmp_path / "none.csv"
    empty.write_text("face\n", encoding="utf-8")
    assert main(["reach", "--faces", str(empty)]) == 2
    assert "selection is empty" in capsys.readouterr().err
    mesh = tmp_path / "tube.stl"
    import trimesh

    phantom = build_phantom("phantom-1")
    trimesh.Trimesh(phantom.tissue.vertices * 1e3, phantom.tissue.faces).export(mesh)
    assert main(["reach", "--anatomy", str(mesh), "--entry-mm", "0,0,26", "--toward-mm", "0,0,0",
                 "--region", "ventricles"]) == 2
    assert "has no named regions" in capsys.readouterr().err


def test_same_seed_same_json_and_the_folder_it_writes(capsys, tmp_path):
    argv = ["reach", "--target-mm", ",".join(map(str, SUPRAGLOTTIS)), "--radius-mm", "1.5",
            "--instrument", "steerable", "--configs", "200", "--rays", "50", "--refine-evaluations", "40", "--quiet"]
    assert main([*argv, "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    printed.pop("timings_s")
    record = printed["instruments"][0]
    assert record["instrument"] == "steerable" and record["reachable"]
    assert set(record["best"]["q"]) == {"endoscope_curvature_per_m", "endoscope_roll_deg", "endoscope_advance_mm",
                                        "tendon_mm", "fiber_roll_deg", "fiber_advance_mm"}
    out = tmp_path / "plan"
    assert main([*argv, "--out", str(out)]) == 0  # the same run again, the table and the folder
    table = capsys.readouterr().out
    assert "steerable     yes" in table and "motor turns: translation" in table
    written = json.loads((out / "reach.json").read_text(encoding="utf-8"))
    written.pop("timings_s")
    stills = written.pop("stills")
    assert json.dumps(written) == json.dumps(printed)  # same seed, same bytes
    if stills["steerable.png"]["written"]:  # without offscreen GL it is recorded as not written
        import cv2

        image = cv2.imread(str(out / "steerable.png"))
        assert image.shape == (480, 640, 3) and image.std() > 10
    else:
        assert stills["steerable.png"]["reason"]
