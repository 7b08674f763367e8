"""Imports go analysis -> sim -> models, never back (the command line, sim/cli.py and
sim/commands/, alone dispatches to analysis)."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
FORBIDDEN = {"models": {"sim", "analysis"}, "sim": {"analysis"}, "analysis": set()}
EXEMPT = ("sim/cli.py", "sim/commands/")


def _imported_packages(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_no_upward_imports(package):
    files = sorted((ROOT / package).rglob("*.py"))
    assert files
    for path in files:
        rel = path.relative_to(ROOT).as_posix()
        if rel.startswith(EXEMPT):
            continue
        bad = _imported_packages(path) & FORBIDDEN[package]
        assert not bad, f"{rel} imports {sorted(bad)}"
