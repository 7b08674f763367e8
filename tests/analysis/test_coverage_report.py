import pytest

from larynx_sim.analysis.coverage_report import coverage_table, summarize, summary_csv_rows


def _record(anatomy, fiber, area, regions, seed=0, protocol="paper"):
    """A run record: the protocol's area and the three measures (laser > paper > strict)."""
    def areas(a):
        return {"area_cm2": a, "laser_cm2": a + 1.0, "paper_cm2": a, "strict_cm2": a - 0.5}

    return {"anatomy": anatomy, "fiber": fiber, "protocol": protocol, "seed": seed, "scored_area_cm2": 20.0,
            **areas(area), "regions": {name: {**areas(a), "scored_area_cm2": 5.0} for name, a in regions.items()}}


def test_table_has_fibers_as_columns_and_the_ratio():
    text = coverage_table(summarize([_record("phantom-1", "traditional", 4.0, {"ventricles": 0.5}),
                                     _record("phantom-1", "steerable", 9.0, {"ventricles": 2.0})]))
    title, note, header, _, total, region = text.splitlines()
    assert title == "protocol: paper" and note.startswith("estimate: the area the run's discovery rate leads to")
    assert header.split() == ["anatomy", "/", "region", "traditional_cm2", "steerable_cm2",
                              "traditional_estimate_cm2", "steerable_estimate_cm2", "traditional_laser_cm2",
                              "steerable_laser_cm2", "traditional_strict_cm2", "steerable_strict_cm2", "scored_cm2",
                              "steerable/traditional"]
    assert total.split() == ["phantom-1", "4.00", "9.00", "-", "-", "5.00", "10.00", "3.50", "8.50", "20.00", "2.25x"]
    assert region.split() == ["ventricles", "0.50", "2.00", "-", "-", "1.50", "3.00", "0.00", "1.50", "5.00", "4.00x"]


def test_the_table_shows_the_estimate_and_its_interval_beside_the_witnessed_area():
    records = [_record("scan", "steerable", a, {}, seed=s) for s, a in enumerate((9.0, 10.0))]
    for r, asymptote in zip(records, (12.0, 14.0)):
        r["estimate"] = {"extrapolation": {"asymptote_cm2": asymptote, "asymptote_interval_cm2": [11.0, None]}}
    summary = summarize(records)
    assert summary[0]["estimate"]["asymptote_cm2"] == 13.0
    assert summary[0]["estimate"]["asymptote_interval_cm2"] == pytest.approx([0.293795, 25.706205], abs=1e-6)
    assert "9.50 +- 0.71 [3.15, 15.85]" in coverage_table(summary) and "13.00 [0.29, 25.71]" in coverage_table(summary)
    one = summarize(records[:1])
    assert "12.00 [11.00, open]" in coverage_table(one)


def test_one_fiber_only_has_no_ratio():
    text = coverage_table(summarize([_record("scan", "steerable", 3.0, {})]))
    assert "steerable/traditional" not in text and "3.00" in text


def test_seeds_give_mean_and_sample_standard_deviation():
    records = [_record("scan", "steerable", a, {"ventricles": a / 2}, seed=s) for s, a in enumerate((1.0, 2.0, 6.0))]
    summary = summarize(records)
    whole, ventricles = summary
    assert whole["seeds"] == [0, 1, 2] and whole["region"] is None and ventricles["region"] == "ventricles"
    assert whole["area_cm2_mean"] == pytest.approx(3.0)
    assert whole["area_cm2_std"] == pytest.approx(2.6457513, rel=1e-6)  # sqrt(((2)^2 + 1 + 3^2) / 2)
    assert whole["laser_cm2_mean"] == pytest.approx(4.0) and ventricles["strict_cm2_mean"] == pytest.approx(1.0)
    assert "3.00 +- 2.65 [-3.57, 9.57]" in coverage_table(summary)  # and the 95 % t-interval
    assert whole["area_cm2_ci95"] == pytest.approx([3.0 - 4.302653 * 2.6457513 / 3 ** 0.5,
                                                    3.0 + 4.302653 * 2.6457513 / 3 ** 0.5], rel=1e-6)
    assert summary_csv_rows(summary)[0]["seeds"] == "0;1;2" and summary_csv_rows(summary)[0]["region"] == ""


def test_angled_fibers_sit_between_traditional_and_steerable_and_keep_the_ratio():
    records = [_record("phantom-1", f, a, {}) for f, a in
               (("steerable", 9.0), ("angled:45", 6.0), ("traditional", 4.0), ("angled:15", 5.0))]
    header, _, total = coverage_table(summarize(records)).splitlines()[2:]
    assert header.split()[3:7] == ["traditional_cm2", "angled:15_cm2", "angled:45_cm2", "steerable_cm2"]
    assert header.split()[-1] == "steerable/traditional"
    assert total.split()[1:5] == ["4.00", "5.00", "6.00", "9.00"] and total.split()[-1] == "2.25x"
