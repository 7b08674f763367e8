"""Offscreen rendering of phantom-1: both cameras, the beam, the coverage overlay, errors."""

import numpy as np
import pytest

from larynx_sim.models.errors import LarynxSimError, ParameterError
from larynx_sim.sim.render import render_model
from larynx_sim.sim.render.scene_renderer import RenderError, SceneRenderer, rendering_fps

W, H = 320, 240
# (tendon [m], fiber roll [rad], fiber advance [m]) where the beam shows and hits the
# tissue within 3 mm: found by a search on phantom-1 (about 100 and 250 beam pixels).
BEAM_POSES = {"endoscope": (1.5e-3, 3.8277, -2.3e-3), "external": (1.6e-3, 2.669, -2.0e-3)}


@pytest.fixture(scope="module")
def built(phantom_scenes):
    return phantom_scenes["steerable"]


@pytest.fixture(scope="module")
def renderers(built):
    """Open renderers by (camera, beam), closed at the end; skips where no GL works."""
    made = {}

    def get(camera, beam=True):
        if (camera, beam) not in made:
            try:
                made[camera, beam] = SceneRenderer(built, W, H, camera=camera, beam=beam)
            except RenderError as exc:  # raised only where the GL context cannot be made
                pytest.skip(f"offscreen rendering unavailable: {exc}")
        return made[camera, beam]

    yield get
    for renderer in made.values():
        renderer.close()


def posed(built, tendon=0.0, roll=0.0, advance=0.0):
    data = built.new_data()
    q = built.start_configuration.copy()
    q[3:] = tendon, roll, advance
    built.configurator.apply(data, q)
    return data


def _beam_pixels(image):
    r, b = image[..., 0].astype(int), image[..., 2].astype(int)
    return int((b - r > 90).sum())


def _green_pixels(image):
    r, g, b = (image[..., i].astype(int) for i in range(3))
    return int(((g > r + 40) & (g > b + 40)).sum())


@pytest.mark.parametrize("camera", ["endoscope", "external"])
def test_picture_has_the_size_and_content(renderers, built, camera):
    image = renderers(camera).render(posed(built))
    assert image.shape == (H, W, 3) and image.dtype == np.uint8
    assert image.std() > 15.0


def test_the_two_cameras_see_different_pictures(renderers, built):
    data = posed(built)
    endoscope, external = renderers("endoscope").render(data), renderers("external").render(data)
    assert np.abs(endoscope.astype(int) - external).mean() > 20.0


@pytest.mark.parametrize("camera", ["endoscope", "external"])
def test_beam_adds_beam_coloured_pixels_and_finds_its_spot(renderers, built, camera):
    data = posed(built, *BEAM_POSES[camera])
    with_beam = renderers(camera)
    on, off = with_beam.render(data), renderers(camera, beam=False).render(data)
    assert _beam_pixels(off) < 5
    assert _beam_pixels(on) > 30
    tip = data.site("instrument/fiber_tip")
    assert with_beam.beam_hit is not None
    assert 0.0 < np.linalg.norm(with_beam.beam_hit - tip.xpos) < 3e-3
    with_beam.render(posed(built))  # straight down the airway: nothing within 3 mm
    assert with_beam.beam_hit is None


def test_renders_repeat_and_follow_the_pose(renderers, built):
    renderer = renderers("external")
    bent, straight = posed(built, 1.5e-3, 0.0, 5e-3), posed(built, 0.0, 0.0, 5e-3)
    first = renderer.render(bent)
    for _ in range(20):
        renderer.render(straight)
    assert np.array_equal(renderer.render(bent), first)
    assert np.abs(renderer.render(straight).astype(int) - first).sum() > 0


@pytest.mark.parametrize("camera", ["endoscope", "external"])
def test_coverage_overlay_colours_the_covered_faces(renderers, built, camera):
    scored = built.anatomy.scored
    covered = scored.vertices[scored.faces].mean(axis=1)[:, 0] > 4e-3  # the +x side
    data = posed(built)
    plain = renderers(camera, beam=False).render(data)
    with SceneRenderer(built, W, H, camera=camera, beam=False, coverage=covered) as renderer:
        overlay = renderer.render(data)
    with SceneRenderer(built, W, H, camera=camera, beam=False, coverage=np.zeros_like(covered)) as renderer:
        assert np.array_equal(renderer.render(data), plain)
    assert _green_pixels(plain) == 0
    assert _green_pixels(overlay) > 0.02 * W * H


def test_bad_arguments_are_one_clear_line(built):
    for kwargs, words in (({"camera": "top"}, "camera 'top' is not allowed"),
                          ({"width": 0}, "width 0 is not allowed"), ({"height": 100.0}, "height 100.0 is not allowed"),
                          ({"coverage": np.ones(5, bool)}, "covered has shape (5,)"),
                          ({"camera": "external", "lookat": [0.0, 1.0]}, "lookat [0.0, 1.0] is not allowed"),
                          ({"laser_range": 0.0}, "laser range 0.0 m is not allowed")):
        with pytest.raises(ParameterError) as info:
            SceneRenderer(built, **kwargs)
        assert words in str(info.value) and "\n" not in str(info.value)


def test_wrong_data_and_closed_renderer_are_errors(built, phantom_scenes):
    try:
        renderer = SceneRenderer(built, 32, 32)
    except RenderError as exc:
        pytest.skip(f"offscreen rendering unavailable: {exc}")
    with renderer, pytest.raises(ParameterError, match="MjData of the built scene"):
        renderer.render(phantom_scenes["traditional"].new_data())
    renderer.close()  # twice is fine
    with pytest.raises(LarynxSimError, match="closed"):
        renderer.render(built.new_data())


def test_missing_gl_is_a_render_error(built, monkeypatch):
    import importlib

    import mujoco

    def no_display(*args):
        raise RuntimeError("eglInitialize failed")

    from larynx_sim.sim.render import offscreen

    monkeypatch.setattr(offscreen, "_failure", None)  # restored at the end: later tests render again
    monkeypatch.setattr(importlib.import_module(mujoco.Renderer.__module__).gl_context, "GLContext", no_display)
    with pytest.raises(RenderError, match="offscreen rendering is unavailable.*eglInitialize failed"):
        SceneRenderer(built, 32, 32)


def test_rendering_fps_is_positive(built):
    try:
        fps = rendering_fps(built, 64, 48, frames=3, camera="external")
    except RenderError as exc:
        pytest.skip(f"offscreen rendering unavailable: {exc}")
    assert fps > 0.0
    with pytest.raises(ParameterError, match="frames 0"):
        rendering_fps(built, frames=0)


def test_render_model_leaves_the_scene_alone(built, renderers):
    ngeom = built.model.ngeom
    renderer = renderers("external")
    assert renderer.model.ngeom > ngeom and renderer.model.nq == built.model.nq
    assert built.spec.geom("tissue/visual").group == 2 and built.model.ngeom == ngeom
    assert "render/beam" not in {built.model.geom(i).name for i in range(ngeom)}


def test_beam_cone_and_external_view_geometry():
    vertices, faces = render_model.cone_mesh(3e-3, np.radians(20.0), segments=16)
    assert np.array_equal(vertices[0], np.zeros(3)) and faces.shape == (16, 3)
    assert np.allclose(np.hypot(vertices[1:, 0], vertices[1:, 1]), 3e-3 * np.tan(np.radians(20.0)))
    assert np.allclose(vertices[1:, 2], 3e-3)
    up, lookat = np.array([0.0, 0.0, 1.0]), np.array([0.01, 0.0, 0.0])
    view = render_model.external_view(lookat, 0.01, up, across=[0.0, 2.0, 0.5])
    back = view.eye - lookat
    assert np.linalg.norm(back) == pytest.approx(0.01 / np.sin(np.radians(22.5)))
    assert np.degrees(np.arcsin(back[2] / np.linalg.norm(back))) == pytest.approx(20.0)
    assert back[1] > 0 and back[0] == pytest.approx(0.0)  # from across the bending plane
    x, y = np.reshape(view.xyaxes(), (2, 3))
    assert x @ y == pytest.approx(0.0, abs=1e-12) and y[2] > 0  # image up is up
