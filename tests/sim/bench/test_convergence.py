"""The convergence bench's line: the N run's estimates against the 8N run, "-" for a
cell with no estimate."""

from larynx_sim.sim.bench.convergence import convergence_detail

ROW = {"anatomy": "phantom-1", "fiber": "steerable", "configs": 10_000, "witnessed_cm2": 18.0,
       "iid_at_8x_cm2": 19.0, "extrapolated_at_8x_cm2": 20.5, "measured_at_8x_cm2": 20.0,
       "asymptote_at_8x_cm2": 21.0, "asymptote_interval_cm2": [20.0, 22.0], "asymptote_inside": True}


def test_the_line_gives_each_estimate_against_the_long_run():
    line = convergence_detail(ROW)
    assert "witnessed 18.00 cm2 (-10.0 %)" in line and "iid 19.00 (-5.0 %)" in line
    assert "discovery-rate 20.50 (+2.5 %)" in line and "measured 20.00 cm2" in line and "(inside)" in line


def test_a_cell_without_an_estimate_prints_a_dash():
    line = convergence_detail(dict(ROW, iid_at_8x_cm2=None, extrapolated_at_8x_cm2=None, asymptote_inside=False))
    assert "iid - (-)" in line and "discovery-rate - (-)" in line and "(outside)" in line
