"""The notebook API: larynx_sim.sim.coverage names what a batch needs, and the first
example of the Python guide (docs/guides/python.md, "A coverage batch") runs with only
those names (shrunk to a few configurations)."""

import re

import numpy as np

from tests.paths import ROOT


def _guide_example() -> str:
    guide = ROOT.joinpath("docs", "guides", "python.md").read_text(encoding="utf-8")
    section = guide.split("## A coverage batch", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_package_exports_what_a_batch_needs():
    import larynx_sim.sim.coverage as coverage
    from larynx_sim.sim.coverage.outputs import CoverageBatch
    from larynx_sim.sim.coverage.run import run_coverage

    assert coverage.CoverageBatch is CoverageBatch and coverage.run_coverage is run_coverage
    assert all(hasattr(coverage, name) for name in coverage.__all__)
    assert {"CoverageBatch", "CoverageJob", "CoverageParams", "SceneDescription"} <= set(coverage.__all__)


def test_the_guide_example_imports_only_the_public_names():
    imports = re.findall(r"^from (\S+) import (.+)$", _guide_example(), re.M)
    assert imports and {module for module, _ in imports} == {"larynx_sim.sim.coverage"}
    import larynx_sim.sim.coverage as coverage

    for _, names in imports:
        assert {n.strip() for n in names.split(",")} <= set(coverage.__all__)


def test_the_guide_example_runs(tmp_path, monkeypatch):
    code = _guide_example().replace("configs=2_000, rays=300", "configs=30, rays=20")
    code = code.replace('"results/notebook"', repr(str(tmp_path / "notebook")))
    assert "configs=30" in code
    namespace = {}
    exec(compile(code, "docs/guides/python.md", "exec"), namespace)  # noqa: S102 -- our own guide
    batch = namespace["batch"]
    assert [r["fiber"] for r in batch.records] == ["traditional", "steerable"]
    assert isinstance(namespace["run"].covered, np.ndarray) and (tmp_path / "notebook" / "coverage.json").exists()
