"""The offscreen coverage picture of phantom-1: size, content, green grows with coverage."""

import cv2
import numpy as np
import pytest

from larynx_sim.models.anatomy.phantom import build_phantom
from larynx_sim.models.errors import ParameterError
from larynx_sim.sim.render.coverage_picture import RenderError, render_coverage_png


@pytest.fixture(scope="module")
def phantom():
    return build_phantom("phantom-1")


@pytest.fixture(scope="module")
def render(phantom, tmp_path_factory):
    """render(name, covered, **kw) -> BGR image; skips where no GL backend works."""
    folder = tmp_path_factory.mktemp("pictures")

    def _render(name, covered, **kwargs):
        try:
            path = render_coverage_png(folder / f"{name}.png", phantom.scored, covered, **kwargs)
        except RenderError as exc:  # raised only where the GL context cannot be made
            pytest.skip(f"offscreen rendering unavailable: {exc}")
        assert path == folder / f"{name}.png"
        assert not [p.name for p in folder.iterdir() if p.name.startswith(".")]  # no temp left
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        assert image is not None and image.dtype == np.uint8
        return image

    return _render


def _green(image):
    """Pixels that are clearly green (BGR)."""
    b, g, r = (image[..., i].astype(int) for i in range(3))
    return (g > r + 40) & (g > b + 40)


def _pink(image):
    b, g, r = (image[..., i].astype(int) for i in range(3))
    return (r > g + 25) & (r > b + 25)


def _lower_half(phantom):
    centroids = phantom.scored.vertices[phantom.scored.faces].mean(axis=1)
    return centroids[:, 2] < np.median(centroids[:, 2])


def test_default_picture_green_grows_with_coverage(phantom, render):
    n = len(phantom.scored.faces)
    none = render("none", np.zeros(n, dtype=bool))
    half = render("half", _lower_half(phantom))
    full = render("all", np.ones(n, dtype=bool))
    for image in (none, half, full):
        assert image.shape == (600, 800, 3)
        assert image.std() > 20  # not blank
    counts = [int(_green(image).sum()) for image in (none, half, full)]
    assert counts[0] == 0
    assert 0.1 * counts[2] < counts[1] < 0.9 * counts[2]
    assert counts[2] > 0.15 * 600 * 800  # the surface fills a good part of the frame
    assert _pink(none).sum() > 0.15 * 600 * 800 and _pink(full).sum() < 0.01 * 600 * 800
    # the covered lower half is drawn low in the picture (image up is +z), in both panels
    rows = np.arange(600)[:, None]
    green, pink = _green(half), _pink(half)
    assert (rows * green).sum() / green.sum() > (rows * pink).sum() / pink.sum() + 100
    assert green[:, :400].sum() > 0.3 * green.sum() and green[:, 400:].sum() > 0.3 * green.sum()


def test_each_face_in_one_panel(phantom, render):
    """Covering only the faces on the -x side shows green in the panel looking from +x."""
    centroids = phantom.scored.vertices[phantom.scored.faces].mean(axis=1)
    centre_x = phantom.scored.bounds[:, 0].mean()
    green = _green(render("minus_x", centroids[:, 0] < centre_x))
    assert green[:, :400].sum() > 0.15 * 400 * 600
    assert green[:, 400:].sum() == 0


def test_view_from_entry_point_and_odd_size(phantom, render):
    n = len(phantom.scored.faces)
    none = render("entry_none", np.zeros(n, dtype=bool), view_from=phantom.entry_point,
                  width=321, height=240)
    folds = render("entry_folds", phantom.scored_regions == 3, view_from=phantom.entry_point,
                   width=321, height=240)
    assert none.shape == folds.shape == (240, 321, 3)
    assert none.std() > 20
    assert _green(none).sum() == 0 and _green(folds).sum() > 0.02 * 321 * 240
    odd = render("odd", _lower_half(phantom), width=401, height=300)
    assert odd.shape == (300, 401, 3) and _green(odd).sum() > 0


def test_bad_input_is_refused(phantom, tmp_path):
    n = len(phantom.scored.faces)
    cases = [(dict(covered=np.zeros(n - 1, dtype=bool)), "covered has shape"),
             (dict(covered=np.zeros(n)), "dtype"),
             (dict(covered=np.zeros(n, dtype=bool), width=0), "width 0 is not allowed"),
             (dict(covered=np.zeros(n, dtype=bool), view_from=[0.0, 0.0]), "view_from"),
             (dict(covered=np.zeros(n, dtype=bool), view_from=phantom.scored.bounds.mean(axis=0)),
              "view_from")]
    for kwargs, message in cases:
        with pytest.raises(ParameterError, match=message):
            render_coverage_png(tmp_path / "x.png", phantom.scored, **kwargs)
    assert not any(tmp_path.iterdir())
