"""Angled-tip (side-firing) fibers: naming, beam axis, design table, scene body, the
coverage laser pass and the CLI (models.endoscope.instrument_choice and where it is wired)."""

import math
import re

import numpy as np
import pytest

from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.models.endoscope.endoscope_spec import EndoscopeDesign
from larynx_sim.models.endoscope.instrument_choice import (
    STEERABLE,
    TRADITIONAL,
    axis_rotation,
    instrument_order,
    parse_instrument,
)
from larynx_sim.models.errors import ParameterError
from larynx_sim.models.sheath.design import Design, design_from_toml
from larynx_sim.sim.cli.main import main
from larynx_sim.sim.coverage.laser import beam_rays, laser_directions
from larynx_sim.sim.coverage.ray_stage import cast_coverage
from larynx_sim.sim.scene.rays import EmbreeRayEngine

# --- names ---------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("text, name, slug, deg", [
    ("angled:30", "angled:30", "angled30", 30.0),
    ("Angled:30.0", "angled:30", "angled30", 30.0),
    ("angled:22.5", "angled:22.5", "angled22.5", 22.5),
    (" angled:90deg ", "angled:90", "angled90", 90.0),
])
def test_angled_names_are_canonical_and_file_safe(text, name, slug, deg):
    fiber = parse_instrument(text)
    assert (fiber.name, fiber.slug, fiber.body) == (name, slug, "traditional")
    assert fiber.beam_offset == pytest.approx(math.radians(deg), abs=1e-15)
    assert parse_instrument(fiber.name) == fiber and parse_instrument(fiber) is fiber


def test_straight_instruments_have_the_tip_axis_as_beam():
    assert parse_instrument("steerable") == STEERABLE and parse_instrument("traditional") == TRADITIONAL
    for fiber in (STEERABLE, TRADITIONAL):
        assert fiber.beam_offset == 0.0 and fiber.beam_axis.tolist() == [0.0, 0.0, 1.0]
    assert STEERABLE.body == "steerable" and TRADITIONAL.slug == "traditional"


@pytest.mark.parametrize("text, message", [
    ("angled:0", "'angled:0': the angle must be a number of degrees in (0, 90]"),
    ("angled:-5", "in (0, 90]"),
    ("angled:90.5", "in (0, 90]"),
    ("angled:nan", "'angled:nan': the angle must be"),
    ("angled:inf", "in (0, 90]"),
    ("angled:", "the angle '' is not a number"),
    ("angled:thirty", "the angle 'thirty' is not a number"),
    ("side", "'side' is not allowed: must be steerable, traditional"),
])
def test_bad_instruments_are_refused_in_one_line(text, message):
    with pytest.raises(ParameterError) as error:
        parse_instrument(text)
    assert message in str(error.value) and "\n" not in str(error.value)


def test_tables_order_traditional_then_angled_by_angle_then_steerable():
    names = ["steerable", "angled:45", "traditional", "angled:7.5", "angled:30"]
    assert sorted(names, key=instrument_order) == ["traditional", "angled:7.5", "angled:30", "angled:45", "steerable"]


# --- beam axis -----------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("deg", [15.0, 30.0, 45.0, 90.0])
def test_beam_axis_is_sin_0_cos_and_the_rotation_takes_z_onto_it(deg):
    fiber = parse_instrument(f"angled:{deg}")
    a = math.radians(deg)
    assert fiber.beam_axis == pytest.approx([math.sin(a), 0.0, math.cos(a)], abs=1e-15)
    about_y = np.array([[math.cos(a), 0.0, math.sin(a)], [0.0, 1.0, 0.0], [-math.sin(a), 0.0, math.cos(a)]])
    assert axis_rotation(fiber.beam_axis)[:, 2] == pytest.approx(fiber.beam_axis, abs=1e-15)
    assert np.allclose(axis_rotation(fiber.beam_axis), about_y, atol=1e-12)


def test_angled_90_pencil_is_perpendicular_to_the_tip_axis():
    axis = parse_instrument("angled:90").beam_axis
    d = laser_directions(50, 0.0, np.random.default_rng(1), axis)
    assert np.abs(d @ [0.0, 0.0, 1.0]).max() < 1e-6 and np.allclose(d, [1.0, 0.0, 0.0], atol=1e-6)


@pytest.mark.parametrize("deg", [30.0, 90.0])
def test_the_cone_is_the_same_draw_turned_onto_the_axis(deg):
    axis, half = parse_instrument(f"angled:{deg}").beam_axis, math.radians(20.0)
    plain = laser_directions(4000, half, np.random.default_rng(3))
    turned = laser_directions(4000, half, np.random.default_rng(3), axis)
    assert np.allclose(turned, plain @ axis_rotation(axis).T, atol=1e-6)
    off_axis = np.degrees(np.arccos(np.clip(turned @ axis, -1.0, 1.0)))
    assert off_axis.max() <= 20.0 + 1e-3 and off_axis.max() > 19.5  # fills the cap, no wider
    assert np.linalg.norm(turned.mean(axis=0) / np.linalg.norm(turned.mean(axis=0)) - axis) < 0.02
    off_tip = np.degrees(np.arccos(np.clip(turned[:, 2], -1.0, 1.0)))
    assert off_tip.min() == pytest.approx(max(deg - 20.0, 0.0), abs=0.5)


def test_beam_rays_of_a_rolled_tip_turn_with_the_roll():
    axis = parse_instrument("angled:90").beam_axis
    roll = np.eye(4)
    roll[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]  # +90 deg about the tip's z
    roll[:3, 3] = [1e-3, 2e-3, 3e-3]
    origins, directions = beam_rays(roll, 10, 0.0, np.random.default_rng(0), axis)
    assert np.allclose(origins, [1e-3, 2e-3, 3e-3]) and np.allclose(directions, [0.0, 1.0, 0.0], atol=1e-6)


def test_a_bad_axis_is_refused():
    with pytest.raises(ParameterError, match=r"beam_axis \[0.0, 0.0, 2.0\] is not allowed: must be a finite"):
        laser_directions(3, 0.1, np.random.default_rng(0), [0.0, 0.0, 2.0])


# --- the laser pass on a wall beside the tip -----------------------------------------------------------------------


def _side_wall() -> TriangleMesh:
    """A plane x = 1 mm beside a tip at the origin that looks along +z, 1 mm cells."""
    y, z = np.meshgrid(np.arange(-4, 5) * 1e-3, np.arange(-4, 5) * 1e-3, indexing="ij")
    vertices = np.column_stack([np.full(y.size, 1e-3), y.ravel(), z.ravel()])
    idx = np.arange(y.size).reshape(y.shape)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel()
    return TriangleMesh(vertices=vertices, faces=np.concatenate([np.column_stack([a, b, d]),
                                                                 np.column_stack([a, d, c])]))


def _wall_hits(fiber: str, roll_deg: float = 0.0) -> int:
    mesh = _side_wall()
    r = math.radians(roll_deg)
    tip = np.eye(4)
    tip[:3, :3] = [[math.cos(r), -math.sin(r), 0.0], [math.sin(r), math.cos(r), 0.0], [0.0, 0.0, 1.0]]
    camera = np.eye(4)
    camera[:3, :3] = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]  # at x = -10 mm, looking along +x
    camera[:3, 3] = [-10e-3, 0.0, 0.0]
    chosen = parse_instrument(fiber)
    stage = cast_coverage(EmbreeRayEngine(mesh), tip[None], camera[None], 500, math.radians(20.0), 3e-3,
                          EndoscopeDesign(), np.random.default_rng(4),
                          beam_axis=chosen.beam_axis if chosen.beam_offset else None)
    assert np.all(stage.seen_hits <= stage.hits)
    return int(stage.hits.sum())


def test_an_angled_beam_reaches_the_wall_beside_the_tip_that_a_straight_one_misses():
    straight, side, half_side = _wall_hits("traditional"), _wall_hits("angled:90"), _wall_hits("angled:30")
    assert straight <= 5  # only the cone's rim, >= 19.5 deg off axis, gets to x = 1 mm within 3 mm
    assert side == 500  # every ray of the side-firing beam meets the wall at 1.0-1.07 mm
    assert 100 < half_side < 500
    assert _wall_hits("angled:90", roll_deg=180.0) == 0  # rolled half a turn it fires away from the wall


# --- design, scene, coverage ---------------------------------------------------------------------------------------


def test_the_angled_cone_is_the_clinical_fibers_unless_its_table_gives_one():
    default = Design()
    assert default.beam_cone("angled:30") == default.beam_cone("traditional") == pytest.approx(math.radians(40))
    assert "angled_fiber" not in default.to_toml_tables()  # designs without it keep their digests
    own = design_from_toml("[angled_fiber]\nbeam_divergence_deg = 25\n")
    assert own.beam_cone("angled:15") == pytest.approx(math.radians(25))
    assert own.beam_cone("traditional") == pytest.approx(math.radians(40))
    assert own.to_toml_tables()["angled_fiber"] == {"beam_divergence_deg": 25.0}
    with pytest.raises(ParameterError, match=r"angled_fiber.beam_divergence_deg = 180 is not allowed"):
        design_from_toml("[angled_fiber]\nbeam_divergence_deg = 180\n")


def test_an_angled_scene_is_the_traditional_body(phantom_scenes):
    from larynx_sim.sim.scene.builder import SceneDescription, build
    from larynx_sim.sim.scene.configuration import configuration_box

    description = SceneDescription(anatomy="phantom-1", instrument="Angled:30.0")
    assert description.instrument == "angled:30"
    built, traditional = build(description), phantom_scenes["traditional"]
    assert (built.model.nbody, built.model.njnt, built.model.ngeom) == (
        traditional.model.nbody, traditional.model.njnt, traditional.model.ngeom)
    assert built.hulls.key == traditional.hulls.key and built.hulls.from_cache  # one CoACD run for all fibers
    box, straight = configuration_box("angled:30"), configuration_box("traditional")
    assert np.array_equal(box.lower, straight.lower) and np.array_equal(box.upper, straight.upper)
    assert box.upper[4] == pytest.approx(2 * math.pi)  # the fiber roll that aims the side beam
    with pytest.raises(ParameterError, match="angled:0"):
        SceneDescription(instrument="angled:0")


def test_a_tiny_coverage_run_with_an_angled_fiber_differs_from_the_straight_one():
    from larynx_sim.sim.coverage.run import CoverageJob, CoverageParams, run_coverage
    from larynx_sim.sim.scene.builder import SceneDescription

    params = CoverageParams(configs=150, rays=40, seed=3)
    runs = {f: run_coverage(CoverageJob(SceneDescription(anatomy="phantom-1", instrument=f), params))
            for f in ("traditional", "angled:45")}
    straight, angled = runs["traditional"], runs["angled:45"]
    assert np.array_equal(straight.q, angled.q)  # same body, same seed: the same configurations
    assert angled.beam_cone == straight.beam_cone == pytest.approx(math.radians(40))
    assert straight.reached.sum() > 20 and angled.reached.sum() > 20
    assert not np.array_equal(straight.hits, angled.hits)
    assert (straight.reached ^ angled.reached).sum() > 10


# --- CLI -----------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("fiber", ["angled:0", "angled:nan", "angled:91", "laser"])
def test_cli_refuses_a_bad_fiber_in_one_line(capsys, fiber):
    with pytest.raises(SystemExit) as exit_:
        main(["coverage", "--fiber", fiber, "--configs", "10", "--rays", "5", "--out", "/nonexistent/x"])
    out, err = capsys.readouterr()
    assert exit_.value.code == 2 and out == "" and err.count("\n") == 1 and f"'{fiber}'" in err and "--fiber" in err


def test_cli_coverage_with_an_angled_fiber_names_its_files_by_slug(capsys, tmp_path):
    import json

    out = tmp_path / "run"
    code = main(["coverage", "--anatomy", "phantom-1", "--fiber", "angled:22.5", "--fiber", "traditional",
                 "--configs", "60", "--rays", "20", "--out", str(out), "--quiet", "--workers", "1"])
    table = capsys.readouterr().out
    assert code == 0
    assert (out / "phantom-1_angled22.5.ply").is_file() and (out / "phantom-1_traditional.ply").is_file()
    header = table.splitlines()[2]  # after the title and the estimate note
    assert header.index("traditional_cm2") < header.index("angled:22.5_cm2")
    assert "steerable/traditional" not in header
    document = json.loads((out / "coverage.json").read_text(encoding="utf-8"))
    assert [r["fiber"] for r in document["runs"]] == ["angled:22.5", "traditional"]
    assert {r["fiber"] for r in document["summary"]} == {"angled:22.5", "traditional"}


# --- studies -------------------------------------------------------------------------------------------------------


def test_a_study_runs_angled_fibers_and_plots_them_under_their_slug():
    from larynx_sim.models.study import study_from_toml
    from larynx_sim.sim.studies.sweep import plot_names, study_job

    study = study_from_toml('[study]\nfibers = ["traditional", "Angled:30.0", "steerable"]\n', "s.toml")
    assert study.fibers == ("traditional", "angled:30", "steerable") and study.n_jobs == 6
    job = study_job(study, study.designs[0].design, "phantom-1", "angled:30", 1)
    assert job.description.instrument == "angled:30"
    assert plot_names(study, ["angled:30"]) == ["pareto_angled30.png"]
    for text, message in (('["angled:30", "angled:30.0"]', "lists 'angled:30.0' twice"),
                          ('["angled:0"]', "s.toml: [study] fibers: 'angled:0': the angle must be")):
        with pytest.raises(ParameterError, match=re.escape(message)):
            study_from_toml(f"[study]\nfibers = {text}\n", "s.toml")
