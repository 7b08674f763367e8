"""Bending angle from photos: renders of the settled sheath with noise and blur, a drawn
sheath that no renderer made, either polarity, and the measure-angle command."""

import json
import math

import cv2
import numpy as np
import pytest

from larynx_sim.analysis.bend_angle import measure_bend_angle, segment_sheath
from larynx_sim.models import __version__ as larynx_sim_version
from larynx_sim.models.errors import ParameterError
from larynx_sim.models.sheath.design import Design
from larynx_sim.models.sheath.kinematics import SheathKinematics
from larynx_sim.sim.cli.main import main
from larynx_sim.sim.render.coverage_picture import RenderError
from larynx_sim.sim.render.sheath_photo import render_sheath_side

FRACTIONS = (0.0, 0.25, 0.5, 0.75, 1.0)  # of full closure


def _degrade(image, rng, blur_px=1.5, noise=12.0):
    """Gaussian blur (sigma [px]) and Gaussian noise (sigma [grey levels])."""
    out = cv2.GaussianBlur(image.astype(np.float32), (0, 0), blur_px) + rng.normal(0.0, noise, image.shape)
    return np.clip(out, 0, 255).astype(np.uint8)


@pytest.fixture(scope="module")
def photos():
    full = SheathKinematics(Design().sheath).tendon_full_closure
    try:
        return [render_sheath_side(Design(), f * full, width=360, height=420) for f in FRACTIONS]
    except RenderError as exc:
        pytest.skip(f"offscreen rendering unavailable: {exc}")


def test_noisy_blurred_renders_give_the_simulated_angle(photos):
    rng = np.random.default_rng(7)
    errors = [measure_bend_angle(_degrade(p.image, rng)).angle_deg - p.phi_deg_sim for p in photos]
    assert photos[-1].phi_deg_sim > 105.0  # the range reaches full closure
    assert max(abs(e) for e in errors) <= 1.0, errors


def test_dark_sheath_on_bright_background(photos):
    rng = np.random.default_rng(8)
    for photo in photos[1::2]:
        measured = measure_bend_angle(_degrade(255 - photo.image, rng)).angle_deg
        assert measured == pytest.approx(photo.phi_deg_sim, abs=1.0)


def test_sense_and_scale_are_reported(photos):
    m = measure_bend_angle(photos[2].image, mm_per_px=photos[2].mm_per_px).as_dict()
    assert m["signed_angle_deg"] < 0.0  # bending to the right of an upward base: clockwise
    assert m["diameter_mm"] == pytest.approx(1.1, abs=0.1)
    assert m["base_at_border"] and m["base_point_px"][1] > m["tip_point_px"][1]


def _drawn_sheath(angle_deg, size=(400, 500), width_px=24, dark=True):
    """A thick polyline that no renderer made: a straight base up from the bottom edge, an
    arc, then a straight tip turned by angle_deg to the left."""
    image = np.full((size[1], size[0], 3), 235 if dark else 20, np.uint8)
    points, heading, p = [], 0.0, np.array([150.0, size[1] + 10.0])
    for step in range(700):
        if 250 <= step < 450:
            heading += math.radians(angle_deg) / 200
        p = p + 0.5 * np.array([-math.sin(heading), -math.cos(heading)])
        points.append(p.copy())
    cv2.polylines(image, [np.round(np.array(points) * 16).astype(np.int32)], False, (40, 40, 40) if dark else
                  (210, 210, 210), width_px, cv2.LINE_AA, shift=4)
    return image


@pytest.mark.parametrize("angle_deg", [10.0, 60.0, 107.0])
def test_drawn_sheath_either_polarity(angle_deg):
    for dark in (True, False):
        m = measure_bend_angle(_drawn_sheath(angle_deg, dark=dark))
        assert m.angle_deg == pytest.approx(angle_deg, abs=0.5)
        assert m.signed_angle_deg == pytest.approx(angle_deg, abs=0.5)  # a left turn: counter-clockwise


def test_fit_length_in_mm_needs_the_scale():
    image = _drawn_sheath(30.0)
    with pytest.raises(ParameterError, match="scale"):
        measure_bend_angle(image, fit_length_mm=1.0)
    m = measure_bend_angle(image, mm_per_px=0.05, fit_length_mm=1.5)
    assert m.fit_length_px == pytest.approx(30.0) and m.angle_deg == pytest.approx(30.0, abs=0.5)


@pytest.mark.parametrize("image, match", [
    (np.full((100, 120, 3), 128, np.uint8), "no sheath"),
    (np.zeros((8, 8), np.uint8), "at least 16 px"),
    (np.zeros((50, 50), np.float32), "uint8"),
])
def test_pictures_without_a_sheath_are_refused(image, match):
    with pytest.raises(ParameterError, match=match):
        measure_bend_angle(image)


def test_segmentation_bridges_the_notch_gaps(photos):
    mask = segment_sheath(photos[0].image)
    count, _ = cv2.connectedComponents(mask)
    assert count == 2  # background and one sheath


def test_cli_measures_in_the_order_given(photos, tmp_path, capsys):
    paths = []
    for i in (3, 1):
        paths.append(str(tmp_path / f"photo_{i}.png"))
        cv2.imwrite(paths[-1], photos[i].image[:, :, ::-1])
    assert main(["measure-angle", *paths, "--json", "--mm-per-px", str(photos[0].mm_per_px)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["images"] == paths
    assert doc["angles_deg"] == pytest.approx([photos[3].phi_deg_sim, photos[1].phi_deg_sim], abs=1.0)
    assert doc["details"][0]["diameter_mm"] == pytest.approx(1.1, abs=0.1)
    assert doc["versions"]["larynx_sim"] == larynx_sim_version
    assert main(["measure-angle", paths[0]]) == 0
    assert "angle_deg" in capsys.readouterr().out


@pytest.mark.parametrize("name, content, match", [
    ("missing.png", None, "does not exist"),
    ("text.png", b"not a picture", "cannot be read"),
])
def test_cli_bad_images_exit_2(tmp_path, capsys, name, content, match):
    path = tmp_path / name
    if content is not None:
        path.write_bytes(content)
    assert main(["measure-angle", str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1 and match in err
