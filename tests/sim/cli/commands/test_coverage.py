"""`larynx-sim coverage`'s command line: the README's main job as typed (no --configs)."""

import pytest

from larynx_sim.sim.cli.main import main
from larynx_sim.sim.coverage.outputs import CoverageBatch


class _Stop(Exception):
    pass


@pytest.mark.parametrize("flags, configs", [([], 10_000), (["--until-converged", "1"], 640_000)])
def test_the_default_run_announces_its_cost_from_the_default_configurations(flags, configs, tmp_path, monkeypatch,
                                                                            capsys):
    """`larynx-sim coverage` without --configs (the README's first command) reaches the
    batch with 10,000 configurations a run, and says the cost of those (it failed on
    None x float before); --until-converged counts its cap."""
    seen = []

    def stop(jobs, **kwargs):
        seen.extend(jobs)
        raise _Stop

    monkeypatch.setattr(CoverageBatch, "run", staticmethod(stop))
    assert main(["coverage", "--out", str(tmp_path / "out"), "--quiet", *flags]) == 1  # _Stop: our own failure
    err = capsys.readouterr().err
    assert len(seen) == 4 and {job.params.configs for job in seen} == {configs}, err
    assert f"4 runs of {configs} configurations x 1000 rays" in err and "_Stop" in err
