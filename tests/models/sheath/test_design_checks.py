import warnings

import pytest

from larynx_sim.models.sheath.design import LAB_DESIGN, Design
from larynx_sim.models.sheath.design_checks import DesignWarning, design_warnings
from larynx_sim.models.sheath.design_file import load_design
from larynx_sim.models.sheath.feasibility import assess


def test_the_papers_designs_raise_no_warning():
    assert design_warnings(Design()) == [] and design_warnings(LAB_DESIGN) == []


def test_a_bend_past_180_deg_and_a_radius_under_the_fibers_are_warned(tmp_path):
    path = tmp_path / "d.toml"
    path.write_text("[sheath]\nn_notches = 20\nnotch_height_mm = 0.25\nnotch_spacing_mm = 0.5\n", encoding="utf-8")
    with pytest.warns(DesignWarning) as record:
        load_design(path)
    text = [str(w.message) for w in record]
    assert any("full bend is 282 deg" in t for t in text)
    assert any("minimum bend radius is 2.48 mm" in t and "6.00 mm" in t for t in text)
    assert all(t.startswith(str(path)) for t in text)


def test_a_bend_under_90_deg_is_warned():
    (warning,) = design_warnings(Design().with_sheath(n_notches=5))
    assert "53.6 deg" in warning and "90 deg" in warning


def test_the_warnings_are_the_feasibility_verdicts_own_lines():
    """Where the two share a rule, the warning is assess's reason, word for word."""
    for design in (Design().with_sheath(n_notches=5), Design().with_sheath(notch_height=0.25e-3)):
        warned = design_warnings(design)
        (shared,) = [r for r in assess(design).reasons if "full bend" in r or "bend radius" in r]
        assert warned == [shared]
    assert design_warnings(Design().with_sheath(notch_height=0.25e-3)) == [
        "the sheath's minimum bend radius is 5.34 mm: under the fiber's minimum of 6.00 mm (min_bend_radius_mm), "
        "the fiber would break at full closure"]


def test_strain_and_channel_are_decided_by_feasibility_not_warned():
    shallow = Design().with_sheath(notch_width=0.85e-3)  # 13.56 % at closure
    assert design_warnings(shallow) == [] and not assess(shallow).feasible


def test_a_plain_design_file_reads_silently(tmp_path):
    path = tmp_path / "d.toml"
    path.write_text("[sheath]\nn_notches = 10\n", encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_design(path)
