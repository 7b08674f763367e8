import pytest

from larynx_sim.analysis.kinematics_report import displacement_steps, format_kinematics_report, kinematics_report
from larynx_sim.models.sheath.kinematics import SheathKinematics
from larynx_sim.sim.physics.sheath_sim import SheathSimulator


def test_steps_run_from_zero_to_closure_including_it():
    values = displacement_steps(1.713e-3, 0.1e-3)
    assert values[0] == 0.0 and values[-1] == 1.713e-3
    assert len(values) == 19
    assert values[17] == pytest.approx(1.7e-3)


def test_exact_multiple_gives_no_duplicate_closure_point():
    values = displacement_steps(1.0e-3, 0.1e-3)
    assert len(values) == 11 and values[-1] == 1.0e-3


def test_report_numbers_come_from_the_kinematics(paper_design):
    report = kinematics_report(paper_design)
    kin = SheathKinematics(paper_design.sheath)
    assert report["phi_max_deg"] == pytest.approx(107.158, abs=1e-3)
    step = report["steps"][10]
    assert step["dl_mm"] == pytest.approx(1.0)
    assert step["tip_x_mm"] == pytest.approx(kin.tip_transform(1e-3)[0, 3] * 1e3, abs=1e-6)
    assert "phi_sim_deg" not in step


def test_compare_sim_adds_simulator_columns_within_tolerance(second_design):
    report = kinematics_report(second_design, simulator=SheathSimulator(second_design))
    for step in report["steps"]:
        assert abs(step["phi_sim_deg"] - step["phi_deg"]) <= 1.0
        assert step["tip_error_mm"] <= 0.10
    text = format_kinematics_report(report)
    assert "phi_sim_deg" in text and "84.6" in text  # 6 x 0.25 / (0.55 + 0.466) rad
