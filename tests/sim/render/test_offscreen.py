"""The one offscreen renderer (sim.render.offscreen): sizes, RGB and depth read-back, GL failures."""

import importlib
import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from larynx_sim.models.errors import InternalError, ParameterError
from larynx_sim.sim.render import offscreen
from larynx_sim.sim.render.offscreen import MAX_SIDE, Offscreen, RenderError, check_image_size, fit_buffer

W, H = 64, 48


def _wall_model(z: float = 0.01, width: int = W, height: int = H) -> mujoco.MjModel:
    """A red box filling the top half of the view of camera `eye` (at the origin, looking
    along -z, image up +y), its face at distance z [m]."""
    spec = mujoco.MjSpec()
    fit_buffer(spec, width, height)
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.05, 0.025, 0.001], pos=[0.0, 0.025, -z - 0.001],
                            rgba=[1.0, 0.0, 0.0, 1.0])
    spec.worldbody.add_camera(name="eye", pos=[0.0, 0.0, 0.0], fovy=60.0)
    model = spec.compile()
    model.vis.map.znear = 1e-3 / model.stat.extent
    model.vis.map.zfar = 0.1 / model.stat.extent
    return model


def _view(model: mujoco.MjModel, width: int = W, height: int = H) -> Offscreen:
    try:
        return Offscreen(model, width, height)
    except RenderError as exc:  # raised only where the GL context cannot be made
        pytest.skip(f"offscreen rendering unavailable: {exc}")


def _posed(model: mujoco.MjModel) -> mujoco.MjData:
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return data


@pytest.mark.parametrize("width, height", [(1, 1), (640, 480), (MAX_SIDE, 2), (np.int64(32), 16)])
def test_sizes_in_range_are_ints(width, height):
    assert check_image_size(width, height) == (int(width), int(height))
    assert all(type(v) is int for v in check_image_size(width, height))


@pytest.mark.parametrize("width, height, words", [
    (0, 480, "width 0 is not allowed"), (640, -1, "height -1 is not allowed"),
    (MAX_SIDE + 1, 480, f"width {MAX_SIDE + 1} is not allowed"), (640.0, 480, "width 640.0"),
    (True, 480, "width True"), ("640", 480, "width '640'"), (None, 480, "width None"),
])
def test_bad_sizes_are_one_clear_line(width, height, words):
    with pytest.raises(ParameterError) as info:
        check_image_size(width, height)
    message = str(info.value)
    assert words in message and f"must be an integer 1 to {MAX_SIDE} [px]" in message and "\n" not in message


def test_size_message_names_the_flag():
    with pytest.raises(ParameterError, match=r"^--height 0 is not allowed"):
        check_image_size(640, 0, ("--width", "--height"))


def test_rgb_is_upright_and_depth_is_metric():
    with _view(_wall_model(0.01)) as view:
        view.update(_posed(view.model), "eye")
        rgb = view.rgb()
        depth = view.depth()
        again = view.rgb()  # depth mode is off again
    assert rgb.shape == (H, W, 3) and rgb.dtype == np.uint8
    assert np.array_equal(rgb, again)
    red = (rgb[..., 0].astype(int) > rgb[..., 1] + 60)
    assert red[: H // 2 - 2].all() and not red[H // 2 + 2:].any()  # the box is up: row 0 is the top
    assert depth.shape == (H, W) and depth.dtype == np.float64
    np.testing.assert_allclose(depth[: H // 2 - 2, W // 2], 0.01, rtol=1e-4)  # along the axis: flat wall
    assert np.isinf(depth[H // 2 + 2:]).all()


def test_scene_takes_flags_and_decorations():
    with _view(_wall_model()) as view:
        view.update(_posed(view.model), "eye")
        plain = view.rgb()
        scene = view.scene
        geom = scene.geoms[scene.ngeom]
        blue = np.array([0.0, 0.0, 1.0, 1.0], np.float32)
        mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_SPHERE, np.array([0.003, 0.0, 0.0]),
                            np.array([0.0, -0.004, -0.01]), np.eye(3).ravel(), blue)
        scene.ngeom += 1
        marked = view.rgb()
    shown = marked[..., 2].astype(int) > marked[..., 0] + 60
    assert shown[H // 2:].sum() > 20 and not (plain[..., 2].astype(int) > plain[..., 0] + 60).any()


def test_buffer_smaller_than_the_picture_is_refused():
    with pytest.raises(ParameterError, match="larger than the model's offscreen buffer 64 x 48 px"):
        Offscreen(_wall_model(), 65, 48)


def test_closed_view_is_an_error_and_close_twice_is_fine():
    view = _view(_wall_model())
    view.close()
    view.close()
    with pytest.raises(InternalError, match="closed"):  # a use after close is our bug, not bad input
        view.rgb()


def test_gl_failure_is_a_render_error_and_not_retried(monkeypatch):
    renderer_module = importlib.import_module(mujoco.Renderer.__module__)
    calls = []

    def no_display(*args):
        calls.append(args)
        raise RuntimeError("eglInitialize   failed\nno device")

    monkeypatch.setattr(offscreen, "_failure", None)  # restored at the end: later tests render again
    monkeypatch.setattr(renderer_module.gl_context, "GLContext", no_display)
    words = r"offscreen rendering is unavailable \(GL backend .*: eglInitialize failed no device"
    with pytest.raises(RenderError, match=words + "$"):
        Offscreen(_wall_model(), W, H)
    with pytest.raises(RenderError, match=words + r" \(failed earlier in this process\)$"):
        Offscreen(_wall_model(), W, H)
    assert len(calls) == 1


def test_too_large_a_buffer_is_retried(monkeypatch):
    def incomplete(*args, **kwargs):
        raise mujoco.FatalError("Offscreen framebuffer is not complete, error 0x8cd6")

    monkeypatch.setattr(offscreen, "_failure", None)
    monkeypatch.setattr(mujoco, "Renderer", incomplete)
    for _ in range(2):
        with pytest.raises(RenderError, match="framebuffer is not complete, error 0x8cd6$"):
            Offscreen(_wall_model(), W, H)


_IMPORT_AND_RENDER = """
import os
import larynx_sim.sim.render.coverage_picture, larynx_sim.sim.render.scene_renderer, larynx_sim.sim.render.sheath_photo
import larynx_sim.sim.coverage.depth_check, larynx_sim.sim.render.offscreen as offscreen
import mujoco
print("MUJOCO_GL after import:", os.environ.get("MUJOCO_GL"))
spec = mujoco.MjSpec()
spec.worldbody.add_geom(size=[0.1, 0, 0])
offscreen.fit_buffer(spec, 8, 8)
try:
    with offscreen.Offscreen(spec.compile(), 8, 8) as view:
        print("rendered", view.rgb().shape)
except offscreen.RenderError as exc:
    print("RenderError", exc)
"""


def _run_fresh(env: dict) -> str:
    result = subprocess.run([sys.executable, "-c", _IMPORT_AND_RENDER], env=env, capture_output=True, text=True,
                            timeout=120, encoding="utf-8")
    assert result.returncode == 0, result.stderr
    return result.stdout


def test_importing_the_renderers_leaves_mujoco_gl_alone():
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "PYOPENGL_PLATFORM")}
    out = _run_fresh(env)
    assert "MUJOCO_GL after import: None" in out
    if "RenderError" in out:  # glfw without a display: the error says what to set
        assert "MUJOCO_GL is unset: set MUJOCO_GL=egl or osmesa before Python starts" in out


def test_egl_chosen_before_import_renders():
    out = _run_fresh({**os.environ, "MUJOCO_GL": "egl"})
    if "RenderError" in out:
        pytest.skip(f"no EGL here: {out.strip()}")
    assert "MUJOCO_GL after import: egl" in out and "rendered (8, 8, 3)" in out


def test_a_picture_is_bounded_by_its_pixels_and_by_the_gl_contexts_side(monkeypatch):
    """Issue 24: 16384 x 16384 (20 GB of CPU GL) is refused by the pixel bound; a side
    over what the GL context reports is refused naming it."""
    with pytest.raises(ParameterError, match=r"--width 16384 x --height 16384 = 268.4 megapixels is not allowed"):
        offscreen.check_image_size(16384, 16384, ("--width", "--height"))
    monkeypatch.setattr(offscreen, "gl_max_side", lambda: (8192, "egl, a small GPU"))
    assert offscreen.check_image_size(8192, 100, ask_gl=True) == (8192, 100)
    with pytest.raises(ParameterError, match=r"width 10000 is not allowed: the GL context here \(egl, a small GPU\) "
                                             r"draws at most 8192 px a side"):
        offscreen.check_image_size(10000, 100, ask_gl=True)
    assert offscreen.check_image_size(10000, 100) == (10000, 100)  # without asking: the flags' own bound only
