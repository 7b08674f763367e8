"""The one offscreen renderer of larynx-sim: a `mujoco.Renderer` made, read and closed here.

    fit_buffer(spec, 640, 480)                # the model's offscreen buffer fits the picture
    with Offscreen(spec.compile(), 640, 480) as view:
        view.update(data, camera="photo", option=option)
        rgb = view.rgb()      # (480, 640, 3) uint8 RGB, row 0 at the top
        depth = view.depth()  # (480, 640) float64 [m] along the view axis, inf where nothing is drawn

The GL backend is mujoco's: `mujoco` picks it from MUJOCO_GL when it is first imported
(egl, osmesa; glfw where unset) and it cannot change later in the process, so MUJOCO_GL
must be set before that (the CLI's `main` sets egl). Nothing here sets it. One GL
context per `Offscreen`, made current at each read, so several can take turns in one
thread; use each from the thread that made it.

Where the GL context or MjrContext cannot be made, `Offscreen` raises RenderError naming
the backend, and every later `Offscreen` of the process raises it again without trying:
MuJoCo 4.1 aborts the process (libc++abi "recursive initialization") when an MjrContext
is made after one failed for want of a GL context (measured: glfw without a display).
A framebuffer the GL cannot allocate (a side over 16384 px here) fails cleanly and is
retried.
"""

from __future__ import annotations

import math
import numbers
import os
import sys
from typing import Self

import mujoco
import numpy as np

from larynx_sim.models.errors import InternalError, ParameterError, RenderError

__all__ = ["MAX_PIXELS", "MAX_SIDE", "Offscreen", "RenderError", "check_image_size", "fit_buffer", "gl_max_side"]

# [px] The largest picture side the flags take: GL_MAX_RENDERBUFFER_SIZE of Mesa llvmpipe
# 22.3 (measured; past it MuJoCo's offscreen framebuffer is incomplete). The GL context of
# the machine may allow less: `gl_max_side` asks it. Memory grows with the area: about 75
# bytes per pixel on llvmpipe (1.2 GB at 4096 x 4096, 20 GB at 16384 x 16384, which no GL
# here allocates), so a picture has at most MAX_PIXELS.
MAX_SIDE = 16384
MAX_PIXELS = 4096 * 4096
_ASK_GL_ABOVE = 2048  # every GL context of the last decade draws this; larger sides are asked
_BACKGROUND = 1.0 - 1e-5  # depths beyond this fraction of the far plane are the cleared background
_RETRYABLE = "framebuffer is not complete"  # MuJoCo's words for a buffer the GL cannot allocate
_failure: RenderError | None = None  # the GL start failure of this process, raised again


def check_image_size(width, height, names: tuple[str, str] = ("width", "height"),
                     ask_gl: bool = False) -> tuple[int, int]:
    """(width, height) [px] as ints; ParameterError naming the flag (`names`) unless each
    is an integer 1 to MAX_SIDE and their product at most MAX_PIXELS; with `ask_gl`, a
    side over 2048 px is also checked against what this machine's GL context reports
    (`gl_max_side`)."""
    for name, value in zip(names, (width, height)):
        if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not 1 <= value <= MAX_SIDE:
            raise ParameterError(f"{name} {value!r} is not allowed: must be an integer 1 to {MAX_SIDE} [px]")
    if width * height > MAX_PIXELS:
        raise ParameterError(f"{names[0]} {width} x {names[1]} {height} = {width * height / 1e6:.1f} megapixels is "
                             f"not allowed: at most {MAX_PIXELS / 1e6:.1f} (4096 x 4096; offscreen GL takes about 75 "
                             "bytes a pixel)")
    if ask_gl and max(width, height) > _ASK_GL_ABOVE:
        side, where = gl_max_side()
        for name, value in zip(names, (width, height)):
            if side is not None and value > side:
                raise ParameterError(f"{name} {value} is not allowed: the GL context here ({where}) draws at most "
                                     f"{side} px a side (its GL_MAX_RENDERBUFFER_SIZE and viewport)")
    return int(width), int(height)


_gl_side: tuple[int | None, str] | None = None


def gl_max_side() -> tuple[int | None, str]:
    """(largest picture side [px] of this machine's GL context, its backend and renderer),
    asked once per process from a 16 x 16 context; (None, why) where no context starts."""
    global _gl_side
    if _gl_side is None:
        _gl_side = None, f"GL backend {gl_backend()}"
        missing = display_missing()
        if missing is None and _failure is None and getattr(mujoco, "GLContext", None) is not None:
            try:
                context = mujoco.GLContext(16, 16)
                try:
                    context.make_current()
                    from OpenGL import GL

                    side = min(int(GL.glGetIntegerv(GL.GL_MAX_RENDERBUFFER_SIZE)),
                               *(int(v) for v in GL.glGetIntegerv(GL.GL_MAX_VIEWPORT_DIMS)))
                    renderer = GL.glGetString(GL.GL_RENDERER).decode("ascii", "replace")
                    _gl_side = side, f"{gl_backend()}, {renderer}"
                finally:
                    context.free()
            except Exception:  # noqa: BLE001 - no context: the renderer says why when it is made
                pass
    return _gl_side


def display_missing() -> str | None:
    """Why the glfw backend cannot open a context here (no display on Linux), else None."""
    if gl_backend() != "glfw" or not sys.platform.startswith("linux"):
        return None
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return None
    if not os.environ.get("MUJOCO_GL", "").strip():  # glfw as mujoco's own choice
        return ("MUJOCO_GL is unset: set MUJOCO_GL=egl or osmesa before Python starts for offscreen GL (glfw, "
                "mujoco's default, needs a display and DISPLAY and WAYLAND_DISPLAY are unset)")
    return ("MUJOCO_GL=glfw needs a display and there is none (DISPLAY and WAYLAND_DISPLAY are unset): set "
            "MUJOCO_GL=egl or osmesa for offscreen rendering")


def fit_buffer(spec: mujoco.MjSpec, width: int, height: int) -> None:
    """Size the spec's offscreen buffer to a width x height [px] picture."""
    spec.visual.global_.offwidth, spec.visual.global_.offheight = width, height


def gl_backend() -> str:
    """The GL backend mujoco picked at its import: egl, osmesa, glfw, ... or none."""
    context = getattr(mujoco, "GLContext", None)
    return "none" if context is None else getattr(context, "__module__", "?").rsplit(".", 1)[-1]


def _unavailable(exc: Exception) -> RenderError:
    """RenderError for a failed GL start, with a hint where MUJOCO_GL came too late."""
    backend, wanted = gl_backend(), os.environ.get("MUJOCO_GL", "").lower().strip()
    hint = ""
    if wanted in ("egl", "osmesa") and wanted != backend:
        hint = f" (MUJOCO_GL={wanted!r} was set after mujoco was imported: set it before Python starts)"
    elif not wanted and backend == "glfw":
        hint = " (MUJOCO_GL is unset: set MUJOCO_GL=egl or osmesa before Python starts for offscreen GL)"
    detail = " ".join(str(exc).split())[:200]
    return RenderError(f"offscreen rendering is unavailable (GL backend {backend}){hint}: {detail}")


def _start(model: mujoco.MjModel, width: int, height: int, max_geom: int) -> mujoco.Renderer:
    """A mujoco.Renderer, or RenderError; a failed GL start is not retried (module docstring)."""
    global _failure
    if _failure is not None:
        raise RenderError(f"{_failure} (failed earlier in this process)")
    missing = display_missing()
    if missing is not None:  # GLFW would warn twice and MuJoCo fail, or abort the process later
        _failure = RenderError(f"offscreen rendering is unavailable (GL backend glfw): {missing}")
        raise _failure
    try:
        return mujoco.Renderer(model, height, width, max_geom=max_geom, font_scale=mujoco.mjtFontScale.mjFONTSCALE_100)
    except Exception as exc:  # any GL failure means: no picture on this machine
        error = _unavailable(exc)
        if _RETRYABLE not in str(exc):
            _failure = error
        raise error from exc


class Offscreen:
    """A width x height [px] offscreen view of `model` (its offwidth and offheight at least
    that; see fit_buffer); max_geom: scene capacity (model geoms plus decorations)."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int, max_geom: int | None = None):
        self._renderer = None
        self.width, self.height = check_image_size(width, height, ask_gl=True)
        buffer = model.vis.global_.offwidth, model.vis.global_.offheight
        if self.width > buffer[0] or self.height > buffer[1]:
            raise ParameterError(f"picture {self.width} x {self.height} px is larger than the model's offscreen "
                                 f"buffer {buffer[0]} x {buffer[1]} px (fit_buffer)")
        self.model = model
        geoms = max(16, 2 * model.ngeom) if max_geom is None else max_geom
        self._renderer = _start(model, self.width, self.height, geoms)

    @property
    def scene(self) -> mujoco.MjvScene:
        """The scene drawn by the next read: flags, and decorations appended after update."""
        return self._live().scene

    def _live(self) -> mujoco.Renderer:
        if self._renderer is None:
            raise InternalError("this offscreen renderer is closed")
        return self._renderer

    def update(self, data: mujoco.MjData, camera: str | int | mujoco.MjvCamera = -1,
               option: mujoco.MjvOption | None = None) -> None:
        """Fill the scene from `data` (its kinematics done) seen by `camera` (name, fixed id
        or MjvCamera) with `option` (geom groups etc.; default: MuJoCo's)."""
        self._live().update_scene(data, camera=camera, scene_option=option)

    def rgb(self) -> np.ndarray:
        """(height, width, 3) uint8 RGB picture of the scene, row 0 at the top."""
        return self._live().render()

    def depth(self) -> np.ndarray:
        """(height, width) float64 depth [m] along the view axis, row 0 at the top, inf where
        nothing is drawn (the cleared far plane)."""
        renderer = self._live()
        renderer.enable_depth_rendering()
        try:
            depth = renderer.render().astype(np.float64)
        finally:
            renderer.disable_depth_rendering()
        far = self.model.vis.map.zfar * self.model.stat.extent
        depth[depth >= _BACKGROUND * far] = math.inf
        return depth

    def close(self) -> None:
        """Free the GL resources (idempotent)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
