import os

import mujoco
import numpy as np
import pytest

from larynx_sim.models.errors import StartCollision
from larynx_sim.models.mjcf_defaults import COLLISION_GROUP, ENDOSCOPE_BIT, INSTRUMENT_BIT, TISSUE_BIT
from larynx_sim.models.scene import instrument_length
from larynx_sim.models.sheath.design import LAB_DESIGN
from larynx_sim.sim.scene.builder import SceneDescription, build
from larynx_sim.sim.scene.configuration import HULL_TOLERANCE
from tests.paths import SCANS

ALL_SCANS = sorted(p.name for p in SCANS.iterdir()) if SCANS.is_dir() else []
SLOW = os.environ.get("LARYNX_SIM_SLOW_TESTS") == "1"


def deepest_start_contact(built) -> float:
    """Deepest contact [m] of any scope or instrument geom with the tissue hulls in the
    `start` keyframe (instrument geoms still inside the channel excepted)."""
    data = built.new_data()
    return built.configurator.penetration(data, built.start_configuration)


def check_start_or_refusal(anatomy: str, instrument: str) -> None:
    try:
        built = build(SceneDescription(anatomy=anatomy, instrument=instrument, design=LAB_DESIGN, tendon_range="lab"))
    except StartCollision as exc:  # a published pose that puts the scope into the wall is refused
        assert "start configuration puts the" in str(exc) and "\n" not in str(exc)
        return
    assert deepest_start_contact(built) <= HULL_TOLERANCE


def test_second_build_reuses_the_cached_hulls(phantom_scenes):
    steerable, traditional = phantom_scenes["steerable"], phantom_scenes["traditional"]
    assert traditional.hulls.from_cache  # same wall, built second
    assert traditional.hulls.key == steerable.hulls.key
    again = build(SceneDescription(anatomy="phantom-1", instrument="steerable"))
    assert again.hulls.from_cache and len(again.hulls.hulls) == len(steerable.hulls.hulls)


@pytest.mark.parametrize("instrument", ["steerable", "traditional"])
def test_start_keyframe_is_the_anatomy_start_and_touches_nothing(phantom_scenes, instrument):
    """The lab's start: the anatomy's configuration with the fiber 3 mm out of the channel."""
    built = phantom_scenes[instrument]
    expected = built.anatomy.start_configuration.copy()
    expected[5] = 3e-3 - instrument_length(built.description.design)
    np.testing.assert_allclose(built.start_configuration, expected)
    data = built.new_data()  # reset to `start` and mj_forward
    assert data.ncon == 0
    np.testing.assert_allclose(data.qpos, built.configurator.qpos(built.start_configuration))


def test_tissue_roles_and_instrument_in_the_scene(phantom_scenes):
    model = phantom_scenes["steerable"].model
    visual = model.geom("tissue/visual")
    assert (visual.contype[0], visual.conaffinity[0], visual.group[0]) == (0, 0, 2)
    hulls = [i for i in range(model.ngeom) if model.geom(i).name.startswith("tissue/hull_")]
    assert len(hulls) > 20
    assert all(model.geom_contype[hulls] == TISSUE_BIT)
    assert all(model.geom_conaffinity[hulls] == INSTRUMENT_BIT | ENDOSCOPE_BIT)
    scope = [i for i in range(model.ngeom) if model.geom(i).name.startswith("endoscope/")
             and model.geom_group[i] == COLLISION_GROUP]
    assert len(scope) > 10 and all(model.geom_contype[scope] == ENDOSCOPE_BIT)
    assert all(model.geom_group[hulls] == COLLISION_GROUP)
    assert model.camera("endoscope/camera").id >= 0
    assert model.site("instrument/fiber_tip").id >= 0


def test_physics_holds_the_start_without_warnings(phantom_scenes):
    built = phantom_scenes["steerable"]
    data = built.new_data()
    for _ in range(500):
        mujoco.mj_step(built.model, data)
    assert all(w.number == 0 for w in data.warning)
    assert np.all(np.isfinite(data.qpos))


@pytest.mark.parametrize("instrument", ["steerable", "traditional"])
def test_scan_start_keyframes_touch_no_tissue(scan_scenes, instrument):
    """larynx3_c1 with the lab's 2021 pose: scope and instrument out of the tissue hulls."""
    assert deepest_start_contact(scan_scenes[instrument]) <= HULL_TOLERANCE


@pytest.mark.skipif(not SLOW or not (SCANS / "larynx2_c2").is_dir(),
                    reason="larynx2_c2's hulls take 90 s cold: set LARYNX_SIM_SLOW_TESTS=1")
def test_table_ii_larynx_start_touches_no_tissue():
    for instrument in ("steerable", "traditional"):
        check_start_or_refusal(str(SCANS / "larynx2_c2"), instrument)


def test_a_start_inside_the_tissue_is_refused_naming_the_anatomy_and_pose(tmp_path):
    """A bare tube narrower than the scope around the entry: never searched around."""
    import trimesh

    tube = trimesh.creation.cylinder(radius=2.0, height=60.0, sections=48)  # mm; the scope is 5.38 mm wide
    tube.export(str(tmp_path / "narrow.stl"))
    with pytest.raises(StartCollision, match=r"anatomy narrow: the start configuration puts the endoscope "
                                             r"(and the instrument )?[0-9.]+ mm into the tissue "
                                             r"\(entry point \[0.0, 0.0, 20.0\] mm"):
        build(SceneDescription(anatomy=str(tmp_path / "narrow.stl"), instrument="traditional",
                               entry_mm=(0.0, 0.0, 20.0), toward_mm=(0.0, 0.0, 0.0)))


@pytest.mark.skipif(not SLOW or not ALL_SCANS, reason="all shared scans: set LARYNX_SIM_SLOW_TESTS=1 (minutes)")
@pytest.mark.parametrize("scan", ALL_SCANS)
@pytest.mark.parametrize("instrument", ["steerable", "traditional"])
def test_every_shared_start_touches_no_tissue(scan, instrument):
    check_start_or_refusal(str(SCANS / scan), instrument)
