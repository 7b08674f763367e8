"""The guides' code runs as written: every Python block of docs/guides/python.md after
the first (tests/sim/coverage/test_public_api.py runs that one, shrunk)."""

import pytest

from tests.docs.markdown import code_blocks
from tests.paths import ROOT

GUIDE = ROOT / "docs" / "guides" / "python.md"
BLOCKS = code_blocks(GUIDE.read_text(encoding="utf-8"), "python")


def test_the_python_guide_has_its_examples():
    assert len(BLOCKS) == 3 and "CoverageBatch.run" in BLOCKS[0]


@pytest.mark.parametrize("number", range(1, len(BLOCKS)))
def test_a_python_guide_block_runs(number, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # the study writes results/ where it runs
    exec(compile(BLOCKS[number], f"{GUIDE}: block {number + 1}", "exec"), {})  # noqa: S102 -- our own guide
    out = capsys.readouterr().out
    if number == 1:
        assert "full bend 125.6 deg" in out and "True" in out  # 12 notches cut 1.0 mm deep: feasible
    else:
        lines = out.splitlines()
        assert [line.split()[0] for line in lines] == ["notch_width_mm=0.95", "notch_width_mm=1.0"]
        assert all(float(line.split()[1]) > 0 for line in lines)
        assert (tmp_path / "results" / "two-depths" / "sweep.json").is_file()
