"""The wheel: what `pip install larynx-sim` puts on a user's machine.

An editable install maps larynx_sim.* onto the checkout's folders, so the rest of the
suite cannot see a module or data file that the wheel leaves out, or a folder that the
wheel installs as a top-level `models` or `sim` package (which would shadow, or be
shadowed by, a user's own). This builds the wheel from a copy of the source tree and
reads it. It needs pip and, unless the index is reachable, setuptools >= 68 already
installed; otherwise it skips. .ci/run installs the wheel and runs it.
"""

from pathlib import Path
import shutil
import subprocess
import sys
import zipfile

import pytest

from tests.paths import ROOT

pytestmark = pytest.mark.packaging

PACKAGES = {"models": "larynx_sim/models", "sim": "larynx_sim/sim", "analysis": "larynx_sim/analysis"}
# Left out of the copy: at the top, what is not source; anywhere, compiled files.
_TOP_LEFT_OUT = {".git", ".ci-venv", ".venv", "venv", "build", "dist", "results", "shared", ".pytest_cache",
                 ".ruff_cache"}
_ANYWHERE_LEFT_OUT = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info", "*.mp4", "node_modules")


def _left_out(folder: str, names: list[str]) -> set[str]:
    top = {n for n in names if n in _TOP_LEFT_OUT} if Path(folder) == ROOT else set()
    return top | _ANYWHERE_LEFT_OUT(folder, names)


def _setuptools_ok() -> bool:
    try:
        import setuptools
    except ImportError:
        return False
    return int(setuptools.__version__.split(".")[0]) >= 68


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> zipfile.ZipFile:
    """The wheel `pip wheel` builds from a copy of this checkout (the copy keeps the
    build's build/ and egg-info out of the working tree)."""
    tmp = tmp_path_factory.mktemp("wheel")
    source = tmp / "src"
    shutil.copytree(ROOT, source, ignore=_left_out)
    command = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "--disable-pip-version-check",
               str(source), "-w", str(tmp / "dist")]
    if _setuptools_ok():
        command.insert(4, "--no-build-isolation")  # no download, no new environment: a few seconds
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=120, encoding="utf-8")
    except (OSError, subprocess.TimeoutExpired) as exc:
        pytest.skip(f"cannot build a wheel here: {exc}")
    if done.returncode != 0:
        pytest.skip(f"cannot build a wheel here (offline, or no build tools?): {done.stderr.strip()[-400:]}")
    (path,) = (tmp / "dist").glob("larynx_sim-*.whl")
    with zipfile.ZipFile(path) as archive:
        yield archive


def test_wheel_holds_only_the_larynx_sim_packages(wheel):
    tops = {name.split("/")[0] for name in wheel.namelist()}
    assert {t for t in tops if not t.endswith(".dist-info")} == {"larynx_sim"}
    for folder in PACKAGES:
        assert folder not in tops, f"the wheel installs a top-level {folder!r} package"


def test_wheel_holds_every_module_of_the_source_folders(wheel):
    """Each .py under models/, sim/ and analysis/ lands under larynx_sim/ (a new
    subpackage missing from pyproject's explicit package list would not)."""
    names = set(wheel.namelist())
    missing = []
    for folder, target in PACKAGES.items():
        for module in (ROOT / folder).rglob("*.py"):
            if "__pycache__" in module.parts:
                continue
            wanted = f"{target}/{module.relative_to(ROOT / folder).as_posix()}"
            if wanted not in names:
                missing.append(wanted)
    assert not missing, f"not in the wheel: {missing}"
    for target in PACKAGES.values():
        assert f"{target}/__init__.py" in names
    assert "larynx_sim/sim/cli/commands/__init__.py" in names


def test_wheel_holds_the_package_data(wheel):
    names = set(wheel.namelist())
    trajectories = sorted(p.name for p in (ROOT / "sim" / "physics" / "trajectories").glob("*.toml"))
    assert trajectories, "sim/physics/trajectories/ has no .toml files"
    missing = [t for t in trajectories if f"larynx_sim/sim/physics/trajectories/{t}" not in names]
    assert not missing, f"trajectories not in the wheel: {missing}"
    assets = [f"larynx_sim/analysis/assets/plotly-report.{kind}" for kind in ("min.js", "json", "LICENSE")]
    assert [a for a in assets if a not in names] == [], "the review page's plotly.js is not in the wheel"


def test_wheel_installs_the_command(wheel):
    (entry_points,) = [n for n in wheel.namelist() if n.endswith(".dist-info/entry_points.txt")]
    text = wheel.read(entry_points).decode()
    assert "[console_scripts]" in text and "larynx-sim = larynx_sim.sim.cli.main:main" in text
