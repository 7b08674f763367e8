"""The output folder of a coverage batch: what `larynx-sim coverage` writes, for library
users too.

    batch = CoverageBatch.run(jobs, workers=4)   # or CoverageBatch.from_runs(runs)
    document = batch.write("results/table2")      # the folder the CLI writes

The folder holds coverage.json (summary, runs, parameters, versions, pictures),
coverage.csv (one row per run), summary.csv (per anatomy, fiber and region) and per run
`<anatomy>_<fiber slug>[_seed<N>]` .ply (the map) and .png (a picture), e.g.
`phantom-1_angled30.ply` for angled:30. It is staged and
replaces an earlier output folder whole (models.files.atomic_files.staged_folder), so it
never mixes two runs. A picture that cannot be made (no OpenGL on the machine) is left
out and recorded in coverage.json's `pictures` with the reason; everything else is
written. Parameters are SI inside and mm / deg in the document.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
import dataclasses
from dataclasses import dataclass
import json
import math
import os
from pathlib import Path

from larynx_sim.analysis.coverage_estimate import estimate_record
from larynx_sim.analysis.coverage_map import CM2_PER_M2, coverage_areas, write_coverage_csv, write_coverage_ply
from larynx_sim.analysis.coverage_report import (
    RUN_COLUMNS,
    SUMMARY_COLUMNS,
    run_record,
    summarize,
    summary_csv_rows,
)
from larynx_sim.models.anatomy.surfaces import Anatomy, TriangleMesh
from larynx_sim.models.endoscope.instrument_choice import run_stem
from larynx_sim.models.errors import ParameterError
from larynx_sim.models.errors import RenderError as _RenderError
from larynx_sim.models.files.atomic_files import atomic_write_text, staged_folder
from larynx_sim.sim.coverage.batch import run_coverage_batch
from larynx_sim.sim.coverage.run import CoverageJob, CoverageRun
from larynx_sim.sim.scene.builder import load_scene_anatomy

FILES = ("coverage.json", "coverage.csv", "summary.csv")  # besides one .ply and .png per run
NOT_ASKED = "not asked for"


def render_picture(path: Path, mesh: TriangleMesh, covered) -> dict:
    """Render the coverage picture of `mesh` to `path`: {"written": True}, or where
    offscreen rendering is unavailable {"written": False, "reason": ...} (nothing
    written). Any other failure propagates."""
    from larynx_sim.sim.render import coverage_picture  # mujoco rendering: only when a picture is made

    try:
        coverage_picture.render_coverage_png(path, mesh, covered)
    except (coverage_picture.RenderError, _RenderError) as exc:
        return {"written": False, "reason": " ".join(str(exc).split())}
    return {"written": True}


def missing_pictures(pictures: dict[str, dict]) -> str | None:
    """One line naming the pictures not made and the first reason, None where all were
    made (or none was asked for); each reason is in the document's `pictures`."""
    missing = [(name, entry["reason"]) for name, entry in pictures.items()
               if not entry["written"] and entry.get("reason") != NOT_ASKED]
    if not missing:
        return None
    return f"not written: {', '.join(name for name, _ in missing)}: {missing[0][1]}"


def batch_parameters(jobs: Sequence[CoverageJob]) -> dict:
    """The `parameters` of the document, mm / deg: the jobs' shared CoverageParams (all
    but the seed), their seeds in order and the design. ParameterError where the jobs
    differ in more than anatomy, fiber and seed (one folder holds one setting)."""
    if not jobs:
        raise ParameterError("a coverage batch needs at least one job")
    params, design = jobs[0].params, jobs[0].description.design.to_toml_tables()
    for job in jobs[1:]:
        if (dataclasses.replace(job.params, seed=params.seed) != params
                or job.description.design.to_toml_tables() != design):
            raise ParameterError("the jobs of one coverage folder must share every parameter and the design "
                                 "(only anatomy, fiber and seed may differ): write other settings to another folder")
    divergence = None if params.divergence is None else round(math.degrees(params.divergence), 9)
    return {"protocol": params.protocol, "configs": params.configs, "rays_per_config": params.rays,
            "divergence_deg": divergence, "laser_range_mm": round(params.laser_range * 1e3, 9),
            "seeds": list(dict.fromkeys(job.params.seed for job in jobs)), "ray_backend": params.backend,
            "camera_check": params.camera_check, "checkpoints": list(params.checkpoints), "design": design}


def _record(run: CoverageRun, anatomy: Anatomy) -> dict:
    """The run's entry of `runs`: its three areas, per region and at each checkpoint."""
    def area_of(mask):
        return coverage_areas(anatomy.scored, mask, anatomy.scored_regions, anatomy.region_names)

    areas = {m: area_of(mask) for m, mask in run.masks.items()}
    checkpoints = {n: {m: area_of(mask) for m, mask in masks.items()} for n, masks in run.checkpoints.items()}
    if checkpoints:
        checkpoints[len(run.q)] = areas
    estimate = estimate_record(anatomy.scored.face_areas * CM2_PER_M2, run.incidence_at())
    return run_record(run, areas, checkpoints, estimate)


@dataclass(frozen=True)
class CoverageBatch:
    """The runs of one batch with what the output folder says of them: the anatomy of
    each run, its record (analysis.coverage_report.run_record), the summary, the
    parameters and the versions that made them."""

    runs: tuple[CoverageRun, ...]
    anatomies: tuple[Anatomy, ...]
    records: tuple[dict, ...]
    summary: list[dict]
    parameters: dict
    versions: dict

    @classmethod
    def from_runs(cls, runs: Sequence[CoverageRun], extra_parameters: dict | None = None) -> CoverageBatch:
        """The batch of finished `runs`; `extra_parameters` join `parameters` (the CLI
        adds its calibration file there)."""
        from larynx_sim.models.files.provenance import versions

        parameters = {**batch_parameters([run.job for run in runs]), **(extra_parameters or {})}
        anatomies = tuple(load_scene_anatomy(run.job.description) for run in runs)
        records = tuple(_record(run, anatomy) for run, anatomy in zip(runs, anatomies))
        batch = cls(tuple(runs), anatomies, records, summarize(list(records)), parameters, versions())
        batch.stems()  # two runs that would write one file are refused here
        return batch

    @classmethod
    def run(cls, jobs: Sequence[CoverageJob], executor=None, workers: int = 1,
            on_done: Callable[[CoverageRun], None] | None = None,
            extra_parameters: dict | None = None) -> CoverageBatch:
        """Run `jobs` (sim.coverage.batch.run_coverage_batch) and return their batch."""
        batch_parameters(jobs)  # refuse a mixed batch before the work
        runs = run_coverage_batch(jobs, executor=executor, workers=workers, on_done=on_done)
        return cls.from_runs(runs, extra_parameters)

    def stems(self) -> list[str]:
        """File stem of each run: anatomy_fiber (the fiber's slug: "angled30" for
        angled:30), with _seed<N> where the batch has several seeds."""
        several = len(self.parameters["seeds"]) > 1
        stems = [run_stem(r["anatomy"], r["fiber"], r["seed"], several) for r in self.records]
        if len(set(stems)) != len(stems):
            twice = next(s for s in stems if stems.count(s) > 1)
            raise ParameterError(f"two runs of the batch would write {twice}.ply: one anatomy, fiber and seed each")
        return stems

    def document(self, pictures: dict[str, dict] | None = None) -> dict:
        """coverage.json: summary, runs, parameters, versions and, once written, pictures."""
        document = {"summary": self.summary, "runs": list(self.records), "parameters": self.parameters,
                    "versions": self.versions}
        if pictures is not None:
            document["pictures"] = pictures
        return document

    def write(self, out: str | os.PathLike, pictures: bool = True, flag: str = "--out",
              report: bool = True) -> dict:
        """Write the output folder `out` (replacing an earlier output whole; a non-empty
        folder of the user's own is refused, naming `flag`) and return coverage.json's
        document. pictures=False: no .png, recorded as not asked for; report=False: no
        report.html (the review page, sim.review.page)."""
        from larynx_sim.analysis.report.params import REPORT_FILE

        with staged_folder(out, flag) as staging:
            made = {}
            for stem, anatomy, run in zip(self.stems(), self.anatomies, self.runs):
                write_coverage_ply(staging / f"{stem}.ply", anatomy.scored, run.hits, run.covered,
                                   (run.configs_reached, run.incidence))
                made[f"{stem}.png"] = (render_picture(staging / f"{stem}.png", anatomy.scored, run.covered)
                                       if pictures else {"written": False, "reason": NOT_ASKED})
            made[REPORT_FILE] = {"written": True} if report else {"written": False, "reason": NOT_ASKED}
            document = self.document(made)
            atomic_write_text(staging / "coverage.json", json.dumps(document, indent=2) + "\n")
            write_coverage_csv(staging / "coverage.csv", [{k: r[k] for k in RUN_COLUMNS} for r in self.records],
                               RUN_COLUMNS)
            write_coverage_csv(staging / "summary.csv", summary_csv_rows(self.summary), SUMMARY_COLUMNS)
            failure = write_review_page(staging) if report else None
            if failure is not None:  # the runs are kept; the page is said missing, like a picture
                made[REPORT_FILE] = {"written": False, "reason": failure}
                document = self.document(made)
                atomic_write_text(staging / "coverage.json", json.dumps(document, indent=2) + "\n")
        return document


def write_review_page(folder: Path) -> str | None:
    """Write folder/report.html (the review page, sim.review.page); the reason where it failed.
    Inside the staging folder, so the page lands with the run; a failure of the page
    never costs the runs."""
    from larynx_sim.analysis.report.params import REPORT_FILE
    from larynx_sim.sim.review.page import write_report

    try:
        write_report(folder)
    except Exception as exc:  # noqa: BLE001 -- any failure of the page: the computed runs still count
        (folder / REPORT_FILE).unlink(missing_ok=True)
        return f"the review page failed ({type(exc).__name__}: {' '.join(str(exc).split())}); " \
               f"`larynx-sim report DIR` tries again"
    return None
