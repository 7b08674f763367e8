"""The documentation site (docs/): it builds offline with warnings as errors, every
internal link and anchor resolves, every module has its API page, and its pages open
from disk in headless Chromium with no console errors and no network request.

The site is built once for the module (about 30 s on 2 cores) into a temporary folder;
LARYNX_SIM_DOCS_HTML names a site built already (`.ci/run` builds it in its own step)
to check that one instead. Skips where Sphinx (the `docs` or `test` extra) is absent;
the browser test also where Chromium is."""

from html.parser import HTMLParser
import importlib.util
import os
from pathlib import Path
import subprocess
import sys
from urllib.parse import unquote, urlsplit

import pytest

from larynx_sim.sim.review.browser import HeadlessChromium, find_chromium
from tests.paths import ROOT
from tests.test_layering import source_modules

missing = [name for name in ("sphinx", "myst_parser", "furo") if importlib.util.find_spec(name) is None]
pytestmark = pytest.mark.skipif(bool(missing), reason=f"{', '.join(missing)} not installed: pip install -e '.[docs]'")
BUILD = [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-n", "-q", "-b", "html"]
PAGES = ("index.html", "guides/coverage.html", "guides/python.html", "reference/design-file.html",
         "api/generated/larynx_sim.sim.coverage.html", "search.html")


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    given = os.environ.get("LARYNX_SIM_DOCS_HTML")
    if given:
        assert (Path(given) / "index.html").is_file(), f"LARYNX_SIM_DOCS_HTML={given} holds no built site"
        return Path(given)
    out = tmp_path_factory.mktemp("docs") / "html"
    done = subprocess.run([*BUILD, "-d", str(out.parent / "doctrees"), str(ROOT / "docs"), str(out)],
                          capture_output=True, text=True, timeout=600, encoding="utf-8")
    assert done.returncode == 0, done.stderr[-4000:]  # -W: a warning fails the build
    return out


class Targets(HTMLParser):
    """The ids of a page and the local targets it links (href, src)."""

    def __init__(self):
        super().__init__()
        self.ids, self.targets = set(), []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if attrs.get("id"):
            self.ids.add(attrs["id"])
        for name in ("href", "src"):
            value = attrs.get(name)
            if value and not urlsplit(value).scheme and not value.startswith("//"):
                self.targets.append(value)


def parsed(path: Path) -> Targets:
    page = Targets()
    page.feed(path.read_text(encoding="utf-8"))
    return page


def test_every_internal_link_and_anchor_resolves(site):
    pages = {path: parsed(path) for path in site.rglob("*.html")}
    broken = []
    for path, page in pages.items():
        for target in page.targets:
            parts = urlsplit(target)
            file = (path.parent / unquote(parts.path)).resolve() if parts.path else path
            if file.is_dir():
                file = file / "index.html"
            if not file.exists():
                broken.append(f"{path.relative_to(site)} -> {target} (no file)")
            elif parts.fragment and file.suffix == ".html":
                ids = pages[file].ids if file in pages else parsed(file).ids
                if unquote(parts.fragment) not in ids:
                    broken.append(f"{path.relative_to(site)} -> {target} (no anchor)")
    assert not broken, "\n".join(broken[:40])
    assert len(pages) > 140  # the guides, the references and an API page per module


def test_every_module_has_its_api_page(site):
    pages = {p.stem for p in (site / "api" / "generated").glob("*.html")}
    modules = set(source_modules())
    assert modules - pages == set(), "modules without an API page"
    coverage = (site / "api" / "generated" / "larynx_sim.sim.coverage.run.html").read_text(encoding="utf-8")
    assert 'id="larynx_sim.sim.coverage.run.CoverageParams"' in coverage  # members documented, not only docstrings


def test_the_figures_of_the_guides_are_on_the_site(site):
    figures = {p.name for p in (ROOT / "docs" / "figures").glob("*.png")}
    assert figures and figures <= {p.name for p in (site / "_images").glob("*.png")}


@pytest.mark.skipif(find_chromium() is None, reason="no Chromium (Debian's `chromium`, or LARYNX_SIM_CHROMIUM)")
def test_pages_open_from_disk_without_console_errors_or_network(site):
    with HeadlessChromium(width=1200, height=900) as browser:
        browser.call("Network.enable")
        for name in PAGES:
            load = browser.open(site / name)
            assert load.errors == [], f"{name}: {load.errors}"
            requests = [e["params"]["request"]["url"] for e in browser.events
                        if e.get("method") == "Network.requestWillBeSent"]
            assert requests and all(url.startswith(("file://", "data:")) for url in requests), (name, requests)
            state = browser.evaluate("""(() => ({
                title: document.title,
                images: Array.from(document.images).every(i => i.complete && i.naturalWidth > 0),
                styled: getComputedStyle(document.body).fontFamily !== '' &&
                        document.querySelector('.sidebar-tree') !== null,
            }))()""")
            assert state["images"] and state["styled"] and "larynx-sim" in state["title"], (name, state)
