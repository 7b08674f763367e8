"""The sections of the design-review page for each kind of results folder (coverage,
sweep, phantom), from its JSON document and plain data read beside it. Areas in cm2."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from larynx_sim.analysis.report import figures, page
from larynx_sim.analysis.report.mesh import PageMesh
from larynx_sim.analysis.report.page import Cell

DIGITS = 3  # decimals of the areas shown (cm2); data-value keeps the document's value


@dataclass(frozen=True)
class MapRun:
    """A run shown on the tissue map: its button label, the anatomy (index into
    TissueMaps.names) and its row of that anatomy's PageMesh.states."""

    label: str
    anatomy: int
    row: int


@dataclass(frozen=True)
class TissueMaps:
    """The tissue maps of a folder: per anatomy its name, page mesh and poses (point,
    unit direction) [m]; the runs; notes (decimation, poses not drawn); the poses' legend name."""

    names: tuple[str, ...]
    meshes: tuple[PageMesh, ...]
    poses: tuple[tuple[tuple[np.ndarray, np.ndarray], ...], ...]
    runs: tuple[MapRun, ...]
    notes: tuple[str, ...] = ()
    pose_name: str = "entry pose"


def _area(value: float) -> Cell:
    return Cell(f"{value:.{DIGITS}f}", value)


def tissue_map_section(maps: TissueMaps | None, missing: str | None = None) -> str:
    """The 3D view with one button per run (one click switches fiber, seed or anatomy)."""
    if maps is None or not maps.runs:
        return page.section("Tissue map (3D)", page.note(missing or "no coverage map (.ply) in this folder"),
                            section_id="tissue")
    fig = figures.tissue_map_figure(maps.meshes, maps.names, maps.poses, maps.pose_name)
    states = [maps.meshes[r.anatomy].states[r.row] for r in maps.runs]
    buttons = page.run_buttons([r.label for r in maps.runs], [r.anatomy for r in maps.runs], states,
                               len(maps.names))
    legend = page.note("Drag to rotate, scroll to zoom. Green: reached and seen (covered under the protocol); "
                       "amber: reached by the laser only; pink: unreached. Blue: the endoscope's entry pose "
                       "(an 8 mm arrow along its axis, ending at the entry point) or the tracked tip poses.")
    return page.section("Tissue map (3D)", buttons, page.figure(fig, page.TISSUE_MAP_ID), legend,
                        *(page.note(n) for n in maps.notes), section_id="tissue")


def _interval(values: Sequence[float | None] | None) -> Cell:
    if not values:
        return Cell("-")
    high = "open" if values[1] is None else f"{values[1]:.2f}"
    return Cell(f"{values[0]:.2f} to {high}", values[0])


def coverage_table(summary: Sequence[dict]) -> str:
    """A row per anatomy, region and fiber: the protocol's witnessed area (mean, standard
    deviation and 95 % t-interval over seeds), beside it the estimated area with its
    interval (the whole surface), the laser-reached, paper and strict means, the scored area."""
    headers = ["anatomy", "region", "fiber", "protocol", "seeds", "witnessed_cm2 mean", "std", "95 % interval",
               "estimate_cm2", "estimate interval", "laser_cm2 mean", "paper_cm2 mean", "strict_cm2 mean",
               "scored_area_cm2"]
    rows = []
    for r in summary:
        estimate = r.get("estimate") or {}
        rows.append([Cell(r["anatomy"]), Cell(figures.region_label(r["region"])), Cell(r["fiber"]),
                     Cell(r["protocol"]), Cell(str(len(r["seeds"])), len(r["seeds"])), _area(r["area_cm2_mean"]),
                     _area(r["area_cm2_std"]), _interval(r.get("area_cm2_ci95")),
                     _area(estimate["asymptote_cm2"]) if estimate.get("asymptote_cm2") is not None else Cell("-"),
                     _interval(estimate.get("asymptote_interval_cm2")), _area(r["laser_cm2_mean"]),
                     _area(r["paper_cm2_mean"]), _area(r["strict_cm2_mean"]), _area(r["scored_area_cm2"])])
    return page.table(headers, rows, "coverage-table")


def coverage_body(document: dict, maps: TissueMaps | None, media: Sequence, map_missing: str | None = None) -> list:
    """The sections of a coverage folder's page."""
    summary, runs, parameters = document["summary"], document["runs"], document["parameters"]
    protocol = parameters["protocol"]
    several = len(parameters.get("seeds", [])) > 1
    seeds = parameters.get("seeds", [])
    body = [page.section(
        "Coverage", page.note(f"protocol: {protocol}; {parameters['configs']} configurations x "
                              f"{parameters['rays_per_config']} rays per run; seeds {', '.join(map(str, seeds))} "
                              f"(mean and sample standard deviation over seeds; std 0 for one seed). "
                              f"Click a header to sort."),
        coverage_table(summary), section_id="table")]
    ratio = figures.ratio_figure(summary)
    body.append(page.section("Steerable / traditional, per region",
                             page.figure(ratio, "ratio-plot") if ratio else
                             page.note("needs both the steerable and the traditional fiber on one anatomy"),
                             section_id="ratio"))
    body.append(tissue_map_section(maps, map_missing))
    convergence = figures.convergence_figure(runs, protocol, several)
    body.append(page.section("Convergence", page.figure(convergence, "convergence-plot"),
                             page.note("solid: the witnessed area at the configurations measured (--checkpoints "
                                       "N,N,... or --until-converged add points); dashed, with its band: where the "
                                       "run's discovery rate leads, to 8 times its configurations "
                                       "(analysis.coverage_estimate; the band spans the decay exponents of its "
                                       "fits)"), section_id="convergence"))
    body.append(page.section("Sampler", page.figure(figures.rejection_figure(runs, several), "rejections-plot"),
                             page.note("accepted configurations and the rejected samples by reason, per run"),
                             section_id="sampler"))
    if media:
        body.append(page.section("Videos and pictures", page.media(media), section_id="media"))
    body.append(page.footer(parameters, document.get("versions", {})))
    return body


def design_anchor(index: int) -> str:
    return f"design-{index}"


def sweep_table(document: dict, toml_links: dict[str, str], job_links: dict[str, list[tuple[str, str]]],
                map_links: dict[str, str] | None = None) -> str:
    """A row per design: feasibility, each fiber's mean and std of the objective (over
    anatomies and seeds; * on the Pareto front), the mechanical cost, the swept values,
    links to its design TOML and its runs' records, and a link that shows its map
    (`map_links`: label -> tissue-map button; "no map" where it has none)."""
    fibers = list(document["per_design"])
    keys = document["study"]["swept_keys"]
    cost_key = document["mechanical_cost"]
    headers = (["design", "feasible"] + keys + [f"{f} mean" for f in fibers] + [f"{f} std" for f in fibers]
               + ["Pareto front", cost_key, "design TOML", "runs", "map"])
    rows, ids = [], []
    for index, design in enumerate(document["designs"]):
        label = design["label"]
        points = {f: next((p for p in document["per_design"][f]["points"] if p["design"] == label), None)
                  for f in fibers}
        front = [f for f in fibers if label in document["per_design"][f]["front"]]
        cost = design["feasibility"].get(cost_key)
        runs = job_links.get(label, [])
        row = [Cell(label), Cell("yes" if design["simulated"] else "no")]
        row += [Cell(str(design["swept"].get(k, "")), design["swept"].get(k, "")) for k in keys]
        row += [_area(points[f]["mean"]) if points[f] else Cell("-", "") for f in fibers]
        row += [_area(points[f]["std"]) if points[f] else Cell("-", "") for f in fibers]
        row += [Cell(", ".join(front) or "-"), Cell("-", "") if cost is None else Cell(f"{cost:.3g}", cost),
                Cell("TOML", label, toml_links.get(label)),
                Cell(f"{len(runs)} run records" if runs else "-", len(runs), runs[0][1] if runs else None),
                Cell("map", label, map_button=(map_links or {})[label]) if label in (map_links or {})
                else Cell("no map" if design["simulated"] else "-", "")]
        rows.append(row)
        ids.append(design_anchor(index))
    return page.table(headers, rows, "sweep-table", row_ids=ids)


def sweep_body(document: dict, toml_links: dict[str, str], job_links: dict[str, list[tuple[str, str]]],
               media: Sequence, maps: TissueMaps | None = None, map_missing: str | None = None,
               design_runs: dict[str, int] | None = None) -> list:
    """The sections of a sweep folder's page; `maps`: a run per design, anatomy and
    fiber (its first seed); `design_runs`: design label -> index of its first run in
    `maps.runs`, the map its point and row link show."""
    study = document["study"]
    anchors = {d["label"]: design_anchor(i) for i, d in enumerate(document["designs"])}
    map_links = {label: page.run_button_id(index) for label, index in (design_runs or {}).items()}
    infeasible = [(d["label"], r) for d in document["designs"] for r in d["feasibility"].get("reasons") or []]
    intro = page.note(f"study {study['name']}: {len(document['designs'])} designs on {', '.join(study['anatomies'])}, "
                      f"fibers {', '.join(study['fibers'])}, protocol {study['protocol']}, {study['configs']} "
                      f"configurations x {study['rays_per_config']} rays, seeds "
                      f"{', '.join(map(str, study['seeds']))}; objective {document['objective']} (mean and std over "
                      f"anatomies and seeds). Click a header to sort, a plotted point or a row's \"map\" to see its "
                      f"design's tissue map (its first seed) and row.")
    body = [page.section("Designs", intro, sweep_table(document, toml_links, job_links, map_links),
                         section_id="designs")]
    if infeasible:
        body.append(page.section("Not simulated", page.pre("\n".join(f"{label}: {reason}"
                                                                      for label, reason in infeasible))))
    plots = []
    for number, key in enumerate(study["swept_keys"]):
        div = f"parameter-{number}"
        plots += [page.figure(figures.sweep_parameter_figure(document, key), div),
                  page.link_points(div, anchors, map_links)]
    body.append(page.section("Coverage against each swept parameter", *plots, section_id="parameters"))
    body.append(page.section("Pareto front", page.figure(figures.pareto_figure(document), "pareto-plot"),
                             page.link_points("pareto-plot", anchors, map_links),
                             page.note(f"mean {document['objective']} against {document['mechanical_cost']}; "
                                       f"grey: dominated designs"), section_id="pareto"))
    body.append(tissue_map_section(maps, map_missing))
    if media:
        body.append(page.section("Videos and pictures", page.media(media), section_id="media"))
    body.append(page.footer({**document.get("parameters", {}), "study": study}, document.get("versions", {})))
    return body


def phantom_body(document: dict, maps: TissueMaps | None, media: Sequence, map_missing: str | None = None) -> list:
    """The sections of a phantom experiment folder's page."""
    rows = [[Cell(name), _area(r["area_cm2"]), _area(r["scored_area_cm2"])]
            for name, r in document["regions"].items()]
    rows.append([Cell(figures.WHOLE), _area(document["area_cm2"]), _area(document["scored_area_cm2"])])
    intro = page.note(f"{document['anatomy']}: {document['poses']} tracked tip poses, {document['poses_reaching']} "
                      f"reach tissue; camera check: {document['camera_check']}")
    body = [page.section("Tissue reached", intro, page.table(["region", "reached_cm2", "scored_cm2"], rows,
                                                              "phantom-table"), section_id="table"),
            tissue_map_section(maps, map_missing)]
    if media:
        body.append(page.section("Videos and pictures", page.media(media), section_id="media"))
    body.append(page.footer(document.get("parameters", {}), document.get("versions", {})))
    return body


def subtitle(kind: str, document: dict) -> str:
    """The line under the title: what folder this is and where the numbers come from."""
    source = {"coverage": "coverage.json", "sweep": "sweep.json", "phantom": "phantom.json"}[kind]
    revision = (document.get("versions") or {}).get("git_revision") or {}
    return (f"larynx-sim {kind} results; every number on this page is from {source} beside it"
            + (f" (git {str(revision.get('commit', ''))[:12]})" if revision else ""))

