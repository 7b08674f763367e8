"""Shared fixtures: the paper design and a second design with other n and h; phantom-1
and larynx3_c1 scenes built once per session."""

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # mujoco picks its GL backend at its first import: before any test module

import pytest  # noqa: E402

from larynx_sim.models.sheath.design import Design, SheathDesign
from tests.paths import SCANS

# A second design for the agreement tests: fewer, taller notches, shorter spacing.
SECOND_SHEATH = SheathDesign(n_notches=6, notch_height=0.25e-3, notch_spacing=1.0e-3)

SECOND_DESIGN_TOML = """\
[sheath]
n_notches = 6
notch_height_mm = 0.25
notch_spacing_mm = 1.0
"""


@pytest.fixture
def paper_design() -> Design:
    return Design()


@pytest.fixture
def second_design() -> Design:
    return Design(sheath=SECOND_SHEATH)


@pytest.fixture
def second_design_file(tmp_path):
    path = tmp_path / "second.toml"
    path.write_text(SECOND_DESIGN_TOML, encoding="utf-8")
    return path


TEST_CACHE_ENV = "LARYNX_SIM_TEST_CACHE"


def _persistent_test_cache() -> Path | None:
    """The suite's own cache, kept between sessions: $LARYNX_SIM_TEST_CACHE, else
    $XDG_CACHE_HOME/larynx-sim/test-cache, else ~/.cache/larynx-sim/test-cache. None
    (a fresh temporary folder, a cold run) when $LARYNX_SIM_TEST_CACHE is "off" or the
    folder cannot be made or written."""
    import os

    explicit = os.environ.get(TEST_CACHE_ENV, "")
    if explicit.lower() == "off":
        return None
    if explicit:
        path = Path(explicit).expanduser()
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        path = (Path(xdg).expanduser() if xdg else Path.home() / ".cache") / "larynx-sim" / "test-cache"
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return path if os.access(path, os.W_OK) else None


def pytest_report_header(config):
    path = _persistent_test_cache()
    where = f"{path} (kept; {TEST_CACHE_ENV}=off for a cold run)" if path else "a fresh temporary folder"
    return f"larynx-sim test cache (CoACD hulls, tissue volumes): {where}"


@pytest.fixture(scope="session", autouse=True)
def _private_cache(tmp_path_factory):
    """Tests never read or write the user's cache (~/.cache/larynx-sim/coacd, volume):
    they use a cache of their own that outlives the session, so the CoACD hulls and
    tissue volumes are built once per machine, not once per run. Its entries are
    keyed like the user's (the wall or solid, the parameters, the CoACD version, the
    cache format), so a change to any of those builds new ones; a change to how hulls
    or volumes are made that keeps the format must bump CACHE_FORMAT there
    (models.collision.convex_decomposition, models.collision.tissue_volume), and .ci/run starts from an
    empty cache. Tests of the cache itself point LARYNX_SIM_CACHE at a tmp_path of
    their own (monkeypatch)."""
    import os

    previous = os.environ.get("LARYNX_SIM_CACHE")
    os.environ["LARYNX_SIM_CACHE"] = str(_persistent_test_cache() or tmp_path_factory.mktemp("larynx-sim-cache"))
    yield
    if previous is None:
        os.environ.pop("LARYNX_SIM_CACHE", None)
    else:
        os.environ["LARYNX_SIM_CACHE"] = previous


@pytest.fixture(scope="session")
def phantom_scenes(_private_cache):
    """phantom-1 with each instrument, built once (the hulls come from the test cache,
    decomposed on the first run on this machine)."""
    from larynx_sim.sim.scene.builder import SceneDescription, build

    return {instrument: build(SceneDescription(anatomy="phantom-1", instrument=instrument))
            for instrument in ("steerable", "traditional")}




@pytest.fixture(scope="session")
def scan_scenes(_private_cache):
    """larynx3_c1 (a real scan from ../shared) with each instrument; skipped without it."""
    if not (SCANS / "larynx3_c1" / "tissue.stl").exists():
        pytest.skip("shared scans not available (../shared/data/larynx)")
    from larynx_sim.sim.scene.builder import SceneDescription, build

    return {instrument: build(SceneDescription(anatomy=str(SCANS / "larynx3_c1"), instrument=instrument))
            for instrument in ("steerable", "traditional")}
