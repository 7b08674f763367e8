"""How big the design-review page of the README's main job is and how fast it opens:
`larynx-sim coverage` with its defaults (both phantoms, both fibers, paper protocol,
10,000 x 1,000), its report.html written, then opened in headless Chromium."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
import tempfile
import time

from larynx_sim.models.errors import ParameterError

PAGE_BUDGET_BYTES = 15_000_000
OPEN_TARGET_S = 3.0


@dataclass(frozen=True)
class ReportBench:
    """The page's size [bytes], the time to write it [s], its first opening in each of
    several fresh browsers and the later ones in one browser [s] (navigation to every
    figure drawn), console errors, and the later openings of a reference page [s]: the
    page's plotly.js and a 3D view of one triangle, the floor that the browser's WebGL
    start sets."""

    size: int
    write_s: float
    first_open_s: tuple[float, ...]
    open_s: tuple[float, ...]
    errors: tuple[str, ...]
    reference_open_s: tuple[float, ...]


def main_job(configs: int = 10_000, rays: int = 1_000):
    """The jobs of the README's `larynx-sim coverage`: both phantoms, both fibers."""
    from larynx_sim.models.sheath.design import LAB_DESIGN
    from larynx_sim.sim.coverage.run import CoverageJob, CoverageParams
    from larynx_sim.sim.scene.builder import SceneDescription

    return [CoverageJob(SceneDescription(anatomy=anatomy, instrument=fiber, design=LAB_DESIGN),
                        CoverageParams(protocol="paper", configs=configs, rays=rays, seed=0))
            for anatomy in ("phantom-1", "phantom-2") for fiber in ("traditional", "steerable")]


def reference_page(path: Path) -> Path:
    """A page like the report's (its plotly.js inline) with a 3D view of one triangle."""
    import plotly.graph_objects as go

    from larynx_sim.analysis.report import page as report_page
    from larynx_sim.models.files.atomic_files import atomic_write_text

    figure = go.Figure(go.Mesh3d(x=[0.0, 1.0, 0.0], y=[0.0, 0.0, 1.0], z=[0.0, 0.0, 0.0], i=[0], j=[1], k=[2]))
    return atomic_write_text(path, report_page.page("reference", "one triangle in 3D",
                                                    [report_page.figure(figure, "reference")]))


def bench_report(opens: int = 5, fresh: int = 3, workers: int = 2, configs: int = 10_000,
                 rays: int = 1_000) -> ReportBench:
    """Run the main job, write its page, open it once in each of `fresh` fresh browsers
    (a new profile each: nothing compiled or cached), then `opens` more times in the
    last one, alternating with the reference page."""
    if not (1 <= fresh <= 20 and 1 <= opens <= 100):
        raise ParameterError(f"fresh {fresh}, opens {opens} are not allowed: fresh must be in [1, 20], opens in "
                             f"[1, 100]")
    from larynx_sim.sim.coverage.outputs import CoverageBatch
    from larynx_sim.sim.review.browser import HeadlessChromium
    from larynx_sim.sim.review.page import write_report

    with tempfile.TemporaryDirectory(prefix="larynx-sim-report-bench-") as tmp:
        out = Path(tmp) / "main-job"
        CoverageBatch.run(main_job(configs, rays), workers=workers).write(out, report=False)
        start = time.perf_counter()
        result = write_report(out)
        write_s = time.perf_counter() - start
        reference = reference_page(Path(tmp) / "reference.html")
        first, later, floor = [], [], []
        for attempt in range(fresh):
            with HeadlessChromium() as browser:
                first.append(browser.open(result.path))
                if attempt == fresh - 1:
                    for _ in range(opens):
                        floor.append(browser.open(reference).seconds)
                        later.append(browser.open(result.path))
    errors = tuple(e for load in first + later for e in load.errors)
    return ReportBench(result.size, write_s, tuple(load.seconds for load in first),
                       tuple(load.seconds for load in later), errors, tuple(floor))
