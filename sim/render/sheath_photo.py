"""A side-on photo of the sheath alone, as in the paper's kinematics verification.

The sheath is settled in MuJoCo at a tendon displacement (sim.physics.sheath_sim), then drawn
by an orthographic camera looking along +y at its bending plane (x right, z up), so
one pixel is the same length everywhere in the picture. The frame is fixed by the
design, not by the bend: the notched chain and end cap (length L from the first notch)
stay within x in [-ro, L], z in [0, L] at every bend, so a series of photos of one
design shares one scale, like a fixed camera on the bench. The straight base tube
runs out through the bottom edge, as the real sheath leaves its holder. Drawn by
sim.render.offscreen (MUJOCO_GL must be set before mujoco is imported).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path

import cv2
import mujoco
import numpy as np

from larynx_sim.models.errors import LarynxSimError, ParameterError
from larynx_sim.models.files.atomic_files import atomic_write_bytes
from larynx_sim.models.scene import build_sheath_only_scene
from larynx_sim.models.sheath.calibration import TendonCalibration
from larynx_sim.models.sheath.design import Design
from larynx_sim.models.sheath.kinematics import SheathKinematics
from larynx_sim.models.sheath.sheath_spec import SheathModelOptions
from larynx_sim.sim.physics.sheath_sim import SheathSimulator
from larynx_sim.sim.render.offscreen import Offscreen, check_image_size, fit_buffer

BACKGROUND_RGB = [0.12, 0.13, 0.15]  # plain dark backdrop; the Nitinol renders bright
MARGIN = 1.0e-3  # [m] free space around the reach of the sheath
BASE_IN_VIEW = 5.0e-3  # [m] straight base tube shown below the first notch
_CAMERA_DISTANCE = 0.05  # [m] in front of the bending plane (orthographic: any will do)


@dataclass(frozen=True)
class SheathPhoto:
    """image: RGB (H, W, 3) uint8, x to the right, z up; mm_per_px: scale [mm/px],
    the same everywhere; phi_deg_sim: the settled simulator's bending angle [deg];
    displacement_m: the commanded tendon displacement [m]."""

    image: np.ndarray
    mm_per_px: float
    phi_deg_sim: float
    displacement_m: float


def _frame(design: Design, width: int, height: int) -> tuple[np.ndarray, float]:
    """Centre (x, z) [m] and vertical extent [m] of the orthographic view."""
    s = design.sheath
    reach = SheathKinematics(s).steering_length + s.end_cap_length
    lo = np.array([-s.outer_radius - MARGIN, -BASE_IN_VIEW])
    hi = np.array([reach + s.outer_radius + MARGIN, reach + s.outer_radius + MARGIN])
    size = hi - lo
    extent = max(size[1], size[0] * height / width)
    return 0.5 * (lo + hi), float(extent)


def _model(design: Design, width: int, height: int) -> tuple[mujoco.MjModel, float]:
    """The sheath-only scene with the photo camera and a plain background, and the
    view's vertical extent [m]."""
    centre, extent = _frame(design, width, height)
    # The base tube runs past the bottom edge of the picture (at z = centre - extent / 2).
    base_length = extent / 2.0 - centre[1] + MARGIN
    spec = build_sheath_only_scene(design, SheathModelOptions(base_length=base_length))
    # Only the headlight, which shines along the view: a lamp to one side shades the
    # tube unevenly and shifts its silhouette's edges by a fraction of a pixel.
    for light in list(spec.lights):
        spec.delete(light)
    fit_buffer(spec, width, height)
    spec.visual.headlight.ambient = [0.55, 0.55, 0.55]
    spec.visual.headlight.diffuse = [0.45, 0.45, 0.45]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    spec.visual.map.znear = 0.01
    spec.add_texture(name="background", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_FLAT, rgb1=BACKGROUND_RGB,
                     rgb2=BACKGROUND_RGB, width=8, height=8)
    camera = spec.worldbody.add_camera(name="photo", pos=[centre[0], -_CAMERA_DISTANCE, centre[1]],
                                       xyaxes=[1, 0, 0, 0, 0, 1])
    camera.proj = mujoco.mjtProjection.mjPROJ_ORTHOGRAPHIC
    camera.fovy = extent  # orthographic: the vertical extent of the view [m]
    return spec.compile(), extent


def render_sheath_side(design: Design, displacement_m: float, width: int = 480, height: int = 560,
                       calibration: TendonCalibration | None = None) -> SheathPhoto:
    """Settle the sheath at commanded tendon displacement [m] and photograph it side-on,
    width x height [px].

    With `calibration`, the sheath is the calibrated one (its pre-curvature) driven
    through the calibration's tendon gain (past its full closure nothing moves);
    without, dl must lie in 0..full closure. RenderError where no GL backend works."""
    width, height = check_image_size(width, height)
    if calibration is not None:
        if not (isinstance(displacement_m, (int, float)) and math.isfinite(displacement_m)
                and displacement_m >= 0.0):
            raise ParameterError(f"tendon displacement {displacement_m!r} m is not allowed: must be a "
                                 "finite number >= 0")
        model_dl = calibration.model_displacement(float(displacement_m), design)
        design = calibration.apply(design)
    else:
        model_dl = displacement_m
    settled = SheathSimulator(design).settle(model_dl)
    model, extent = _model(design, width, height)
    data = mujoco.MjData(model)
    data.qpos[:] = settled.notch_angles
    mujoco.mj_forward(model, data)
    image = _render(model, data, width, height)
    return SheathPhoto(image=image, mm_per_px=extent * 1e3 / height,
                       phi_deg_sim=float(np.degrees(settled.bend_angle)),
                       displacement_m=float(displacement_m))


def _render(model: mujoco.MjModel, data: mujoco.MjData, width: int, height: int) -> np.ndarray:
    """RGB (height, width, 3) uint8 from the `photo` camera: visual geoms only."""
    option = mujoco.MjvOption()
    option.geomgroup[:] = 0
    option.geomgroup[2] = 1  # the `visual` class (models.mjcf_defaults.VISUAL_GROUP)
    option.sitegroup[:] = 0
    option.tendongroup[:] = 0
    with Offscreen(model, width, height, max_geom=max(64, 2 * model.ngeom)) as view:
        view.update(data, "photo", option)
        return view.rgb()


def write_sheath_still(path: str | Path, design: Design, displacement_m: float, width: int = 480,
                       height: int = 560, calibration: TendonCalibration | None = None) -> SheathPhoto:
    """render_sheath_side, written to `path` as a PNG (atomically); returns the photo."""
    photo = render_sheath_side(design, displacement_m, width, height, calibration)
    ok, png = cv2.imencode(".png", photo.image[:, :, ::-1])
    if not ok:
        raise LarynxSimError(f"OpenCV could not encode the sheath still for '{path}'")
    atomic_write_bytes(Path(path), png.tobytes())
    return photo
