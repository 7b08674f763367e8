"""The endoscope view of phantom-1: the scope's own light at the tip dimming with distance,
the black corners of the image circle, the green aiming spot at the projected beam hit
and following `beam_axis`, and the physics scene left alone."""

from dataclasses import replace
import math

import mujoco
import numpy as np
import pytest

from larynx_sim.models.anatomy.tissue_spec import TISSUE_RGBA
from larynx_sim.models.endoscope.instrument_choice import parse_instrument
from larynx_sim.models.errors import ParameterError
from larynx_sim.sim.render import render_model
from larynx_sim.sim.render.offscreen import Offscreen
from larynx_sim.sim.render.scene_renderer import RenderError, SceneRenderer
from larynx_sim.sim.scene.builder import with_instrument

W, H = 320, 240
# A valid steerable configuration of phantom-1 (the sampler's, seed 2) with the fiber tip
# about 3 mm below the wall above it: its aiming spot shows beside the tip, and an
# angled beam's (30 deg) spot 20 px higher.
Q_SPOT = [5.1135, 0.0495, 0.0157, 0.0009, -1.6553, -0.007]


@pytest.fixture(scope="module")
def built(phantom_scenes):
    return phantom_scenes["steerable"]


def _renderer(built, **kwargs) -> SceneRenderer:
    try:
        return SceneRenderer(built, W, H, camera=kwargs.pop("camera", "endoscope"), **kwargs)
    except RenderError as exc:  # raised only where the GL context cannot be made
        pytest.skip(f"offscreen rendering unavailable: {exc}")


def posed(built, q=None, scope_advance=None):
    data = built.new_data()
    q = built.start_configuration.copy() if q is None else np.array(q, float)
    if scope_advance is not None:
        q[2] = scope_advance
    built.configurator.apply(data, q)
    return data


def _own_pose(model, data) -> mujoco.MjData:
    """MjData of the renderer's model posed from the scene's qpos, camera and lights placed."""
    own = mujoco.MjData(model)
    own.qpos[:] = data.qpos
    mujoco.mj_kinematics(model, own)
    mujoco.mj_comPos(model, own)
    mujoco.mj_camlight(model, own)
    return own


def _project(model, own, point) -> np.ndarray:
    """(u, v) [px] of a world point in the endoscope camera, from its fovy (pinhole)."""
    cam = model.camera("endoscope/camera").id
    local = own.cam_xmat[cam].reshape(3, 3).T @ (np.asarray(point) - own.cam_xpos[cam])  # looks along -z
    focal = 0.5 * H / math.tan(math.radians(model.cam_fovy[cam]) / 2.0)
    return np.array([W / 2 + focal * local[0] / -local[2], H / 2 - focal * local[1] / -local[2]])


def _spot_centre(image) -> tuple[np.ndarray, int]:
    """Centroid (u, v) [px] of the aiming spot's saturated green core, and its pixel count."""
    r, g, b = (image[..., i].astype(int) for i in range(3))
    v, u = np.nonzero((g > 200) & (r < 110) & (b < 110))
    return np.array([u.mean() + 0.5, v.mean() + 0.5]) if len(u) else np.full(2, np.nan), len(u)


def test_the_scope_light_is_on_the_tip_and_alone(built):
    with _renderer(built, beam=False) as renderer:
        model = renderer.model
        light, cam = model.light(render_model.SCOPE_LIGHT).id, model.camera("endoscope/camera").id
        assert model.light_bodyid[light] == model.cam_bodyid[cam]
        assert np.allclose(model.light_pos[light], model.cam_pos[cam])
        assert model.light_type[light] == mujoco.mjtLightType.mjLIGHT_SPOT
        assert model.light_attenuation[light][2] > 1e3  # 1 / m^2: dims within millimetres
        assert [bool(model.light_active[i]) for i in range(model.nlight)] == [i == light for i in range(model.nlight)]
        assert np.all(model.vis.headlight.diffuse == 0.0) and np.all(model.vis.headlight.ambient < 0.05)
        for advance in (0.0, 0.012):  # it travels with the scope, looking where the camera looks
            own = _own_pose(model, posed(built, scope_advance=advance))
            assert np.allclose(own.light_xpos[light], own.cam_xpos[cam], atol=1e-9)
            assert np.allclose(own.light_xdir[light], -own.cam_xmat[cam].reshape(3, 3)[:, 2], atol=1e-9)


def test_near_tissue_renders_brighter_than_far_tissue(built):
    """At the start pose, tissue within 8 mm of the tip is twice as bright as tissue past
    16 mm (under the old headlight the far tissue was the brighter, 0.8x)."""
    data = posed(built)
    with _renderer(built, beam=False) as renderer:
        image = renderer.render(data).astype(float)
        with Offscreen(renderer.model, W, H) as view:
            view.update(_own_pose(renderer.model, data), "endoscope/camera")
            depth = view.depth()
    tissue = (image[..., 0] > image[..., 1] + 40) & np.isfinite(depth)
    luma = image.mean(axis=2)
    near, far = tissue & (depth < 8e-3), tissue & (depth > 16e-3)
    assert near.sum() > 2000 and far.sum() > 2000
    assert luma[near].mean() > 1.6 * luma[far].mean()


def test_mucosa_material_and_image_circle_are_the_endoscope_view_only(built):
    data = posed(built)
    with _renderer(built, beam=False) as renderer:
        image = renderer.render(data)
        tissue = renderer.model.geom("tissue/visual")
        assert renderer.model.mat_specular[tissue.matid[0]] == pytest.approx(render_model.MUCOSA_SPECULAR)
    assert not image[:4, :4].any() and not image[-4:, -4:].any()  # the corners are outside the circle
    assert image[H // 2 - 10:H // 2 + 10, :40].mean() > 20.0  # the left and right edges are inside
    with _renderer(built, camera="external", beam=False) as renderer:
        outside = renderer.render(data)
        assert render_model.SCOPE_LIGHT not in {renderer.model.light(i).name for i in range(renderer.model.nlight)}
        assert renderer.model.vis.headlight.diffuse[0] > 0.5
    assert outside[:4, :4].min() > 100  # the external view keeps its light background


def test_aiming_spot_is_at_the_projected_beam_hit_and_follows_the_beam_axis(built):
    data = posed(built, Q_SPOT)
    spots = []
    for degrees in (0.0, 30.0):
        axis = [math.sin(math.radians(degrees)), 0.0, math.cos(math.radians(degrees))]
        with _renderer(built, beam_axis=axis) as renderer:
            centre, pixels = _spot_centre(renderer.render(data))
            own = _own_pose(renderer.model, data)
            hit = renderer.beam_hit
            assert hit is not None
            tip = own.site_xpos[renderer.model.site("instrument/fiber_tip").id]
            direction = (hit - tip) / np.linalg.norm(hit - tip)
            assert direction @ own.site_xmat[renderer.model.site("instrument/fiber_tip").id].reshape(3, 3)[:, 2] \
                == pytest.approx(math.cos(math.radians(degrees)), abs=1e-6)
            assert pixels > 50
            assert np.linalg.norm(centre - _project(renderer.model, own, hit)) < 2.0
            spots.append(centre)
    assert np.linalg.norm(spots[1] - spots[0]) > 15.0


def test_beam_cone_follows_the_beam_axis(built):
    axis = np.array([math.sin(math.radians(40.0)), 0.0, math.cos(math.radians(40.0))])
    with _renderer(built, beam=True, beam_axis=axis) as renderer:
        model = renderer.model
        mesh = model.mesh("render/beam")
        vertices = model.mesh_vert[mesh.vertadr[0]:mesh.vertadr[0] + mesh.vertnum[0]].astype(float)
        geom = model.geom("render/beam").id
        site = model.site("instrument/fiber_tip").id
        assert model.geom_rgba[geom] == pytest.approx(render_model.BEAM_RGBA)  # the instrument's shade is not its
        body = model.site_bodyid[site]  # the tip's own visual geoms are shaded, the physics scene's are not

        def tip_colours(m):
            return [m.geom_rgba[i][:3] for i in range(m.ngeom) if m.geom_bodyid[i] == body and m.geom_group[i] == 2
                    and m.geom_contype[i] == 0 and not m.geom(i).name.startswith("render/")]

        scene, shaded = tip_colours(built.model), tip_colours(model)
        assert len(scene) == len(shaded) > 0
        assert np.allclose(np.array(shaded), render_model.INSTRUMENT_SHADE * np.array(scene), atol=1e-6)
    # mesh frame -> body frame -> the tip site's frame
    g_rot, s_rot = np.zeros(9), np.zeros(9)
    mujoco.mju_quat2Mat(g_rot, model.geom_quat[geom])
    mujoco.mju_quat2Mat(s_rot, model.site_quat[site])
    in_body = vertices @ g_rot.reshape(3, 3).T + model.geom_pos[geom]
    in_site = (in_body - model.site_pos[site]) @ s_rot.reshape(3, 3)
    apex = in_site[np.argmin(np.linalg.norm(in_site, axis=1))]
    rim = in_site[np.linalg.norm(in_site, axis=1) > 1e-4]
    assert np.linalg.norm(apex) < 1e-6
    centre = rim.mean(axis=0) - apex
    assert centre / np.linalg.norm(centre) == pytest.approx(axis, abs=1e-6)


def test_beam_axis_defaults_to_the_scenes_instrument(built):
    angled = replace(built, description=with_instrument(built.description, "angled:30"))
    with _renderer(angled, beam=False) as renderer:
        assert renderer.beam_axis == pytest.approx(parse_instrument("angled:30").beam_axis)
    with _renderer(built, beam=False) as renderer:
        assert renderer.beam_axis == pytest.approx([0.0, 0.0, 1.0])


@pytest.mark.parametrize("axis", [[0.0, 0.0, 2.0], [math.nan, 0.0, 1.0], [0.0, 1.0], "z"])
def test_bad_beam_axis_is_one_clear_line(built, axis):
    with pytest.raises(ParameterError) as info:
        SceneRenderer(built, W, H, beam_axis=axis)
    assert "beam_axis" in str(info.value) and "unit vector" in str(info.value) and "\n" not in str(info.value)


def test_the_physics_scene_is_left_alone(built):
    before = built.spec.to_xml()
    lights, materials = len(built.spec.lights), len(built.spec.materials)
    with _renderer(built) as renderer:
        renderer.render(posed(built, Q_SPOT))
    assert built.spec.to_xml() == before
    assert (len(built.spec.lights), len(built.spec.materials)) == (lights, materials)
    tissue = built.spec.geom("tissue/visual")
    assert tissue.material == "" and list(tissue.rgba) == pytest.approx(TISSUE_RGBA)
    assert built.model.nmat == materials and built.model.nlight == lights
