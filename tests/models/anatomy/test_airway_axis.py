import numpy as np
import pytest

from larynx_sim.models.anatomy.airway_axis import (
    AirwayAxis,
    airway_axis,
    crop_between,
    loop_area_centroid,
    plane_loops,
    section_points,
)
from larynx_sim.models.anatomy.phantom import build_phantom
from larynx_sim.models.errors import InputFileError


@pytest.fixture(scope="module")
def phantom():
    return build_phantom("phantom-1")


def test_a_section_of_the_phantom_is_one_closed_loop_with_its_area(phantom):
    loops = plane_loops(phantom.scored, np.array([0.0, 0.0, -10e-3]), np.array([0.0, 0.0, 1.0]))
    assert len(loops) == 1
    area, centre = loop_area_centroid(loops[0], np.array([0.0, 0.0, 1.0]))
    assert 200e-6 < area < 300e-6 and np.linalg.norm(centre[:2]) < 1e-3  # the 18 mm subglottis, on the axis

    up = np.array([0.0, 0.0, 1.0])
    ring = section_points(phantom.scored, np.array([0.0, 0.0, -10e-3]), up, 12, 0.7)
    loop = loops[0]
    radius = np.linalg.norm(loop[:, :2], axis=1).mean()
    assert ring.shape == (12, 3) and np.allclose(ring[:, 2], -10e-3)  # in the section, round it, 70 % out
    assert np.allclose(np.linalg.norm(ring[:, :2], axis=1), 0.7 * radius, rtol=0.1)
    assert section_points(phantom.scored, np.array([0.0, 0.0, 1.0]), up).shape == (0, 3)  # above it: no section


def test_the_centerline_runs_up_the_axis_and_the_glottis_is_at_the_true_folds(phantom):
    axis = airway_axis(phantom.scored, [0.0, 0.0, 1.0])
    assert np.abs(axis.points[:, :2]).max() < 1.5e-3  # the phantom's axis is z
    assert abs(axis.glottis_point[2]) < 2e-3  # the origin is at the true-fold edges
    assert 70e-6 < axis.glottis_area < 120e-6  # 92 mm2 by the phantom's design
    height, direction = axis.height_above_glottis(np.array([[0.0, 0.0, 10e-3], [0.0, 0.0, 0.2]]))
    assert abs(height[0] - 10e-3) < 2e-3 and abs(height[1] - 0.2) < 2e-3  # past the top, straight on
    assert direction[1] @ [0, 0, 1] > 0.999
    again = AirwayAxis.from_toml_table(axis.to_toml_table(), "test")
    assert np.allclose(again.points, axis.points, atol=1e-6) and again.glottis == axis.glottis


def test_the_crop_keeps_the_band_around_the_glottis(phantom):
    axis = airway_axis(phantom.scored, [0.0, 0.0, 1.0])
    cropped = crop_between(phantom.scored, axis, 5e-3, 8e-3)
    z = cropped.vertices[cropped.faces].mean(axis=1)[:, 2] - axis.glottis_point[2]
    assert z.min() > -6e-3 and z.max() < 9e-3 and z.min() < -4e-3 and z.max() > 7e-3


def test_upside_down_there_is_still_an_axis_but_a_flat_sheet_has_none(phantom):
    assert len(airway_axis(phantom.scored, [0.0, 0.0, -1.0]).points) > 20
    from larynx_sim.models.anatomy.surfaces import TriangleMesh

    sheet = TriangleMesh(np.array([[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0.0]]), np.array([[0, 1, 2]]))
    with pytest.raises(InputFileError, match="closed sections"):
        airway_axis(sheet, [0.0, 0.0, 1.0])
