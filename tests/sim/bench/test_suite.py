from larynx_sim.sim.bench.suite import bench_settle


def test_settle_benchmark_measures_both_cases(paper_design):
    results = bench_settle(paper_design, repeats=4)
    assert [r.name for r in results] == ["settle_from_rest", "settle_from_previous"]
    for r in results:
        assert r.repeats == 4 and 0 < r.median_s <= r.p90_s
        assert "steps" in r.detail


def test_ray_stage_benchmark_replays_the_same_rays_raw(phantom_scenes):
    from larynx_sim.sim.bench.suite import bench_ray_stage

    stage, raw = bench_ray_stage("phantom-1", configs=40, repeats=2)
    assert (stage.name, raw.name) == ("ray_stage_per_config", "raw_embree_per_config")
    assert 0 < raw.median_s and 0 < stage.median_s
    assert "40000 laser" in stage.detail and "of raw" in stage.detail


def test_protocol_benchmark_reports_its_stages(phantom_scenes):
    from larynx_sim.sim.bench.suite import bench_protocol

    (result,) = bench_protocol("phantom-1", "traditional", configs=60, rays=50)
    assert result.name == "coverage_paper" and result.repeats == 1
    assert "sampling" in result.detail and "60 configurations x 50 rays" in result.detail
    (strict,) = bench_protocol("phantom-1", "traditional", configs=60, rays=50, protocol="strict", target_s=None)
    assert strict.name == "coverage_strict" and "--protocol strict" in strict.detail


def test_table2_needs_the_shared_larynx_or_an_anatomy():
    from larynx_sim.sim.bench.suite import table2_anatomy

    assert table2_anatomy("some/scan") == "some/scan"
    found = table2_anatomy("phantom-1")
    assert found is None or found.endswith("larynx2_c2")


def test_the_command_line_offers_every_benchmark():
    from larynx_sim.sim.bench.suite import BENCHMARKS
    from larynx_sim.sim.cli.commands.bench import BENCH_CHOICES

    assert tuple(BENCH_CHOICES) == BENCHMARKS


def test_physics_sweep_stays_finite_and_counts_what_it_sees(phantom_scenes):
    """A small version of `bench --only physics`: every step counted, no NaN, no MuJoCo
    warning (the depth is pinned in tests/sim/physics/test_contacts.py)."""
    from larynx_sim.sim.bench.suite import physics_contact_sweep

    sweep = physics_contact_sweep(phantom_scenes["steerable"], targets=40, hold_steps=5)
    assert sweep.steps == 200 and sweep.nans == 0 and sweep.warnings == 0
    assert sweep.deepest >= 0.0 and sweep.over_0_5mm <= sweep.over_0_2mm <= sweep.steps
