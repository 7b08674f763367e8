"""Write the figures of the guides, docs/figures/*.png, the same bytes every time.

    python docs/make_figures.py                 # every figure (about 1 min on 2 cores, hulls cached)
    python docs/make_figures.py --only report-coverage
    python docs/make_figures.py --out DIR       # into DIR instead of docs/figures
    python docs/make_figures.py --rerun-study   # also run the worked study again (about 8 min)

Each figure is made by larynx-sim's own commands, as the guide that shows it says:

- endoscope-phantom-1.png (guides/rendering.md): `larynx-sim render --trajectory
  aim-spot.csv --still FILE --width 480 --height 360`, the endoscope's view at the end
  of a two-keyframe trajectory on phantom-1;
- reach-ventricle-steerable.png (guides/planning.md): `larynx-sim reach --target-mm
  7.6,0.1,1.3 --radius-mm 1 --instrument steerable`, the endoscope's still at the best
  configuration;
- report-coverage.png (the README, guides/review-page.md): `larynx-sim coverage`, the
  main job (both phantoms, both fibers, 10,000 x 1,000), its report.html opened in
  headless Chromium (sim.review.browser), the run phantom-1 / steerable chosen and the
  page's 3D tissue-map section taken as a PNG; skipped, with a line, where Chromium is
  absent;
- notch-study-coverage-vs-notches.png (guides/studies.md): the worked study's plot of
  coverage against the notch count (analysis.sweep_plots), drawn from
  docs/figures/notch-study-sweep.json, the sweep.json of `larynx-sim sweep
  examples/notch-study.toml` (kept in git because the study takes about 8 minutes on 2
  cores: more than a figure script should run). `--rerun-study` runs the study again
  and rewrites that file first.

Every run is seeded, the pictures are drawn without timestamps, and PNGs are written
without metadata that changes, so a second run gives the same bytes on the same machine
(tests/docs/test_make_figures.py checks it, with LARYNX_SIM_SLOW_TESTS=1). Offscreen
GL and a different MuJoCo, Chromium or matplotlib can change pixels between machines.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys
import tempfile

HERE = Path(__file__).resolve().parent
FIGURES = HERE / "figures"
STUDY_FILE = HERE.parent / "examples" / "notch-study.toml"
STUDY_DATA = FIGURES / "notch-study-sweep.json"
WINDOW = (792, 1000)  # [px] the browser's window: the tissue section is then 760 px wide
SHOWN_RUN = "phantom-1 / steerable"
AIM_SPOT = ("t_s,endoscope_curvature_per_m,endoscope_roll_deg,endoscope_advance_mm,tendon_mm,fiber_roll_deg,"
            "fiber_advance_mm\n0,0,0,0,0,0,-13\n3,5.1,2.8,15.7,0.9,-94.8,-7\n")


def _cli(*argv: str) -> None:
    from larynx_sim.sim.cli.main import main

    code = main(list(argv))
    if code != 0:
        raise SystemExit(f"make_figures: larynx-sim {' '.join(argv)} exited with {code}")


def _copy(source: Path, out: Path) -> None:
    """`source`'s bytes into `out` atomically (an interrupted run leaves the old figure)."""
    from larynx_sim.models.files.atomic_files import atomic_write_bytes

    atomic_write_bytes(out, source.read_bytes())


def endoscope_view(out: Path, work: Path) -> None:
    trajectory = work / "aim-spot.csv"
    trajectory.write_text(AIM_SPOT, encoding="utf-8")
    _cli("render", "--trajectory", str(trajectory), "--still", str(out), "--width", "480", "--height", "360",
         "--quiet")


def reach_still(out: Path, work: Path) -> None:
    _cli("reach", "--target-mm", "7.6,0.1,1.3", "--radius-mm", "1", "--instrument", "steerable", "--quiet",
         "--out", str(work / "plan"))
    _copy(work / "plan" / "steerable.png", out)


def report_map(out: Path, work: Path) -> bool:
    from larynx_sim.sim.review.browser import HeadlessChromium, find_chromium

    if find_chromium() is None:
        print(f"make_figures: no Chromium: {out.name} left as it is", file=sys.stderr)
        return False
    folder = work / "coverage"
    _cli("coverage", "--quiet", "--out", str(folder))  # the main job as the README gives it
    with HeadlessChromium(width=WINDOW[0], height=WINDOW[1]) as browser:
        load = browser.open(folder / "report.html")
        if load.errors:
            raise SystemExit(f"make_figures: the review page logged errors: {load.errors}")
        buttons = "Array.from(document.querySelectorAll('#tissue-map-runs button'))"
        chosen = browser.evaluate(f"(() => {{ const b = {buttons}.find(b => b.textContent === {SHOWN_RUN!r}); "
                                  "if (b) b.click(); return !!b; })()")
        if not chosen:
            raise SystemExit(f"make_figures: the review page has no run {SHOWN_RUN!r}")
        browser.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
        from larynx_sim.models.files.atomic_files import atomic_write_bytes

        atomic_write_bytes(out, browser.screenshot("#tissue"))
    return True


def notch_study_plot(out: Path, work: Path) -> None:
    from larynx_sim.analysis.sweep_plots import write_plots

    document = json.loads(STUDY_DATA.read_text(encoding="utf-8"))
    write_plots(work, document)
    _copy(work / "coverage_vs_sheath.n_notches.png", out)


def rerun_study(work: Path) -> None:
    folder = work / "study"
    _cli("sweep", str(STUDY_FILE), "--out", str(folder), "--quiet", "--no-report")
    from larynx_sim.models.files.atomic_files import atomic_write_text

    text = (folder / "sweep.json").read_text(encoding="utf-8")
    shared = HERE.parent.parent / "shared"  # the runner's ../shared, kept relative in the committed file
    atomic_write_text(STUDY_DATA, text.replace(str(shared.resolve()), "../shared"))


FIGURES_MADE = {
    "endoscope-phantom-1": endoscope_view,
    "reach-ventricle-steerable": reach_still,
    "report-coverage": report_map,
    "notch-study-coverage-vs-notches": notch_study_plot,
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", action="append", choices=sorted(FIGURES_MADE), help="this figure only (repeatable)")
    parser.add_argument("--out", type=Path, default=FIGURES, help="where to write the PNGs (default docs/figures)")
    parser.add_argument("--rerun-study", action="store_true", help="run the worked study again first (minutes)")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="larynx-sim-figures-") as tmp:
        if args.rerun_study:
            rerun_study(Path(tmp))
        for name in args.only or FIGURES_MADE:
            work = Path(tmp) / name
            work.mkdir()
            if FIGURES_MADE[name](args.out / f"{name}.png", work) is not False:
                print(f"wrote {args.out / name}.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
