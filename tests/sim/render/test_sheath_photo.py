"""The side-on sheath photo: settled angle, uniform scale, PNG written whole."""

import math

import cv2
import numpy as np
import pytest

from larynx_sim.models.errors import ParameterError
from larynx_sim.models.sheath.calibration import TendonCalibration
from larynx_sim.models.sheath.design import Design
from larynx_sim.sim.physics.sheath_sim import SheathSimulator
from larynx_sim.sim.render.offscreen import RenderError
from larynx_sim.sim.render.sheath_photo import render_sheath_side, write_sheath_still


def _render(*args, **kwargs):
    try:
        return render_sheath_side(*args, **kwargs)
    except RenderError as exc:  # raised only where the GL context cannot be made
        pytest.skip(f"offscreen rendering unavailable: {exc}")


@pytest.fixture(scope="module")
def straight():
    return _render(Design(), 0.0, width=240, height=280)


def test_photo_carries_the_settled_angle(paper_design):
    photo = _render(paper_design, 0.8e-3, width=200, height=240)
    assert photo.image.shape == (240, 200, 3) and photo.image.dtype == np.uint8
    assert photo.phi_deg_sim == pytest.approx(math.degrees(SheathSimulator(paper_design).settle(0.8e-3).bend_angle))
    assert photo.displacement_m == 0.8e-3


def test_scale_is_the_sheath_width_and_the_base_leaves_the_bottom_edge(straight):
    bright = straight.image.max(axis=2) > 128
    width_px = bright[-3].sum()  # the base tube on the bottom row
    assert width_px * straight.mm_per_px == pytest.approx(1.1, abs=2.5 * straight.mm_per_px)
    assert not bright[:3].any() and not bright[:, -3:].any()  # the tip stays inside the frame


def test_one_design_one_scale():
    a = _render(Design(), 0.0, width=120, height=140)
    b = _render(Design(), 1.7e-3, width=120, height=140)
    assert a.mm_per_px == b.mm_per_px


def test_calibrated_photo_follows_the_calibration():
    calibration = TendonCalibration(slope=math.radians(50.0) * 1e3, intercept=math.radians(8.0))
    photo = _render(Design(), 0.6e-3, width=120, height=140, calibration=calibration)
    assert photo.phi_deg_sim == pytest.approx(8.0 + 50.0 * 0.6, abs=0.5)


def test_still_is_written_whole(tmp_path):
    path = tmp_path / "still.png"
    try:
        photo = write_sheath_still(path, Design(), 0.5e-3, width=120, height=140)
    except RenderError as exc:
        pytest.skip(f"offscreen rendering unavailable: {exc}")
    image = cv2.imread(str(path))
    assert image is not None and np.array_equal(image[:, :, ::-1], photo.image)
    assert [p.name for p in tmp_path.iterdir()] == ["still.png"]


@pytest.mark.parametrize("kwargs, match", [
    ({"width": 0}, "width 0 is not allowed"),
    ({"height": 100.5}, "height 100.5 is not allowed"),
])
def test_bad_size_is_refused(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        render_sheath_side(Design(), 0.0, **kwargs)


def test_displacement_past_closure_is_refused():
    with pytest.raises(ParameterError, match="full closure"):
        render_sheath_side(Design(), 5e-3, width=64, height=64)
