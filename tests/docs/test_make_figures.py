"""docs/make_figures.py writes every figure of the guides, and a second run writes the
same bytes. The study plot (from committed data, a second) runs in the default suite;
the whole script, twice (a few minutes: the main job, a render, a reach, a browser), with
LARYNX_SIM_SLOW_TESTS=1."""

import importlib.util
import os

from PIL import Image
import pytest

from tests.paths import ROOT
from tests.test_readme import docs_text

SLOW = os.environ.get("LARYNX_SIM_SLOW_TESTS") == "1"
FIGURES = ROOT / "docs" / "figures"


def _script():
    spec = importlib.util.spec_from_file_location("make_figures", ROOT / "docs" / "make_figures.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_figure_is_made_by_the_script_and_shown_by_a_guide():
    committed = {p.stem for p in FIGURES.glob("*.png")}
    assert committed == set(_script().FIGURES_MADE)
    guides = docs_text()
    assert [name for name in committed if f"figures/{name}.png" not in guides] == []


def _run_twice(tmp_path, *only):
    script = _script()
    flags = [arg for name in only for arg in ("--only", name)]
    for run in ("a", "b"):
        assert script.main([*flags, "--out", str(tmp_path / run)]) == 0
    return sorted(p.name for p in (tmp_path / "a").glob("*.png"))


def _same_figures(tmp_path, names):
    assert names
    for name in names:
        first, second = (tmp_path / run / name for run in ("a", "b"))
        assert first.read_bytes() == second.read_bytes(), f"{name}: a second run wrote other bytes"
        assert Image.open(first).size == Image.open(FIGURES / name).size, f"{name}: not the committed figure's size"


def test_the_study_plot_is_drawn_again_byte_for_byte(tmp_path):
    names = _run_twice(tmp_path, "notch-study-coverage-vs-notches")
    assert names == ["notch-study-coverage-vs-notches.png"]
    _same_figures(tmp_path, names)


@pytest.mark.skipif(not SLOW, reason="set LARYNX_SIM_SLOW_TESTS=1 (minutes: the main job, a render, a reach)")
def test_the_whole_script_twice_writes_the_same_bytes(tmp_path):
    _same_figures(tmp_path, _run_twice(tmp_path))
