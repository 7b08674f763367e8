from dataclasses import asdict
import math

import pytest

from larynx_sim.models.errors import InputFileError, LarynxSimError, ParameterError
from larynx_sim.models.sheath.design import (
    LAB_DESIGN,
    Design,
    FiberDesign,
    SheathDesign,
    design_from_toml,
    design_to_toml,
)
from larynx_sim.models.sheath.design_checks import DesignWarning
from larynx_sim.models.sheath.design_file import load_design


def test_each_fiber_has_its_own_cone_by_default():
    f = FiberDesign()
    assert f.beam_divergence is None  # the fiber's own cone: 2 asin(NA)
    assert math.degrees(f.beam_cone) == pytest.approx(60.0)
    assert math.degrees(Design().beam_cone("traditional")) == pytest.approx(40.0)


def test_beam_divergence_wider_than_the_fiber_allows_is_refused():
    with pytest.raises(ParameterError,
                       match=r"fiber.beam_divergence_deg = 70 is not allowed: must be in \(0, 60\] deg"):
        design_from_toml("[fiber]\nbeam_divergence_deg = 70\n")
    narrower = design_from_toml("[fiber]\nbeam_divergence_deg = 40\n")
    assert math.degrees(narrower.beam_cone("steerable")) == pytest.approx(40.0)
    other_na = design_from_toml("[fiber]\nnumerical_aperture = 0.22\n")
    assert math.degrees(other_na.fiber.beam_cone) == pytest.approx(2 * math.degrees(math.asin(0.22)))


def test_the_traditional_fiber_has_its_own_table_and_the_lab_design_no_end_cap():
    design = design_from_toml("[traditional_fiber]\ndiameter_mm = 0.4\nbeam_divergence_deg = 30\n")
    assert design.traditional.diameter == pytest.approx(0.4e-3)
    assert math.degrees(design.beam_cone("traditional")) == pytest.approx(30.0)
    assert LAB_DESIGN.sheath.end_cap_length == 0.0 and LAB_DESIGN.sheath.notch_width == pytest.approx(0.935e-3)
    over_lab = design_from_toml("[sheath]\nn_notches = 8\n", base=LAB_DESIGN)
    assert over_lab.sheath.n_notches == 8 and over_lab.sheath.end_cap_length == 0.0


def test_toml_round_trip_keeps_every_value():
    design = Design(sheath=SheathDesign(n_notches=7, notch_height=0.21e-3, precurvature=math.radians(10)),
                    fiber=FiberDesign(beam_divergence=math.radians(60)))
    text = design_to_toml(design)
    assert "notch_height_mm = 0.21" in text and "precurvature_deg = 10.0" in text
    back = design_from_toml(text)
    for part in ("sheath", "fiber"):
        assert asdict(getattr(back, part)) == pytest.approx(asdict(getattr(design, part)), rel=1e-12)


def test_the_recoverable_strain_is_a_percentage_that_round_trips():
    assert SheathDesign().recoverable_strain == 0.08
    design = design_from_toml("[sheath]\nrecoverable_strain_pct = 6.5\n")
    assert design.sheath.recoverable_strain == pytest.approx(0.065, rel=1e-15)
    text = design_to_toml(design)
    assert "recoverable_strain_pct = 6.5\n" in text and "recoverable_strain_pct = 8.0" in design_to_toml(Design())
    assert design_from_toml(text) == design


@pytest.mark.parametrize("value, match", [
    ("nan", r"^sheath.recoverable_strain_pct = nan is not allowed: must be finite$"),
    ("0", r"^sheath.recoverable_strain_pct = 0 is not allowed: must be in \[0.1, 20\] % \(superelastic"),
    ("50", r"^sheath.recoverable_strain_pct = 50 is not allowed: must be in \[0.1, 20\] % \(superelastic"),
])
def test_a_recoverable_strain_outside_0_to_20_pct_is_refused_in_one_line(value, match):
    with pytest.raises(ParameterError, match=match):
        design_from_toml(f"[sheath]\nrecoverable_strain_pct = {value}\n")
    assert design_from_toml("[sheath]\nrecoverable_strain_pct = 20\n").sheath.recoverable_strain == 0.2


def test_file_values_are_millimetres_and_degrees(tmp_path):
    path = tmp_path / "d.toml"
    path.write_text("[sheath]\nnotch_height_mm = 0.25\nprecurvature_deg = 5\n[fiber]\nbeam_divergence_deg = 60\n",
                    encoding="utf-8")
    with pytest.warns(DesignWarning, match="minimum bend radius is 5.34 mm"):  # taller notches bend tighter
        design = load_design(path)
    assert design.sheath.notch_height == pytest.approx(0.25e-3)
    assert design.sheath.precurvature == pytest.approx(math.radians(5))
    assert design.fiber.beam_divergence == pytest.approx(math.radians(60))
    assert design.sheath.notch_spacing == SheathDesign().notch_spacing  # left out: default


def test_no_file_gives_the_paper_design():
    assert load_design(None) == Design()


@pytest.mark.parametrize("table, match", [
    ("[sheath]\nnotch_height_mm = nan", r"sheath.notch_height_mm = nan .*finite"),
    ("[sheath]\nnotch_height_mm = -0.1", r"sheath.notch_height_mm = -0.1 .*\[0.02, 2\] mm"),
    ("[sheath]\nnotch_spacing_mm = 0", r"sheath.notch_spacing_mm = 0 .*\[0.05, 10\] mm"),
    ("[sheath]\nnotch_width_mm = 1.1", r"notch_width_mm = 1.1 .*leave material.*1.1"),
    ("[sheath]\ninner_diameter_mm = 1.2", r"inner_diameter_mm = 1.2 .*< outer_diameter_mm = 1.1"),
    ("[sheath]\nn_notches = 0", r"n_notches = 0 .*between 1 and 100"),
    ("[sheath]\nn_notches = 2.5", r"n_notches = 2.5 .*integer"),
    ("[sheath]\nn_notches = true", r"n_notches = True .*integer"),
    ("[sheath]\nnotch_height_mm = 'big'", r"notch_height_mm = 'big' .*number"),
    ("[sheath]\nprecurvature_deg = 120", r"precurvature_deg = 120 .*\[0, 107.16\) deg"),
    ("[sheath]\nnotch_hieght_mm = 0.2", r"unknown key 'notch_hieght_mm'"),
    ("[sheet]\nn_notches = 3", r"unknown table \[sheet\]"),
    ("[fiber]\nnumerical_aperture = 1.5", r"numerical_aperture = 1.5 .*\[0.01, 1\]"),
    ("[fiber]\ncladding_diameter_mm = 0.95", r"cladding_diameter_mm = 0.95 .*fit in the sheath"),
    ("[fiber]\ncore_diameter_mm = 0.3", r"core_diameter_mm = 0.3 .*<= cladding_diameter_mm = 0.225"),
])
def test_bad_values_are_refused_with_value_and_allowed_range(table, match):
    with pytest.raises(ParameterError, match=match):
        design_from_toml(table)


def test_broken_and_missing_files(tmp_path):
    broken = tmp_path / "broken.toml"
    broken.write_text("[sheath\nn_notches = ", encoding="utf-8")
    with pytest.raises(InputFileError, match="not valid TOML"):
        load_design(broken)
    with pytest.raises(InputFileError, match="does not exist"):
        load_design(tmp_path / "nope.toml")
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(LarynxSimError):
        load_design(binary)


def test_constructor_validates_si_values_too():
    with pytest.raises(ParameterError, match="notch_height_mm = -0.19"):
        SheathDesign(notch_height=-0.19e-3)


def test_designs_are_frozen():
    with pytest.raises(AttributeError):
        SheathDesign().n_notches = 3
