"""The plotly figures of the design-review page, from plain data (coverage.json's
summary and runs, sweep.json, PageMesh tissue maps). Areas in cm2, lengths on the page
in mm (the maps' vertices come in metres)."""

from __future__ import annotations

from collections.abc import Sequence
import math

import numpy as np
import plotly.graph_objects as go

from larynx_sim.analysis.report.mesh import STATE_NAMES, PageMesh
from larynx_sim.models.se3 import perpendicular

WHOLE = "whole surface"  # the label of the summary's region None
# unreached tissue pink (the PLY maps' TISSUE_RGB), reached only amber, reached and seen green (COVERED_RGB)
STATE_COLOURS = ("rgb(217,140,133)", "rgb(240,170,30)", "rgb(40,190,70)")
POSE_COLOUR = "rgb(30,60,200)"
_FONT = {"family": "system-ui, sans-serif", "size": 13}


def _layout(**extra) -> dict:
    """A plain layout without plotly's default template (it would be repeated per figure)."""
    return {"template": "none", "font": _FONT, "margin": {"l": 60, "r": 20, "t": 40, "b": 60}, **extra}


def region_label(region: str | None) -> str:
    return WHOLE if region is None else region


def ratio_figure(summary: Sequence[dict]) -> go.Figure | None:
    """Bars of the steerable/traditional ratio of the protocol's mean area per region,
    one group per anatomy, with the seed spread propagated where there are several
    seeds; None where no anatomy has both fibers (or a traditional area above 0)."""
    cells = {}
    for row in summary:
        cells.setdefault((row["anatomy"], row["region"]), {})[row["fiber"]] = row
    figure = go.Figure()
    for anatomy in dict.fromkeys(a for a, _ in cells):
        regions, ratios, errors = [], [], []
        for (name, region), fibers in cells.items():
            steer, trad = fibers.get("steerable"), fibers.get("traditional")
            if name != anatomy or steer is None or trad is None or trad["area_cm2_mean"] <= 0:
                continue
            ratio = steer["area_cm2_mean"] / trad["area_cm2_mean"]
            relative = math.hypot(steer["area_cm2_std"] / steer["area_cm2_mean"] if steer["area_cm2_mean"] else 0.0,
                                  trad["area_cm2_std"] / trad["area_cm2_mean"])
            regions.append(region_label(region))
            ratios.append(ratio)
            errors.append(ratio * relative)
        if regions:
            figure.add_bar(x=regions, y=ratios, name=anatomy, error_y={"type": "data", "array": errors},
                           hovertemplate="%{x}: %{y:.2f}x<extra>" + anatomy + "</extra>")
    if not figure.data:
        return None
    figure.add_hline(y=1.0, line={"color": "grey", "dash": "dot"})
    figure.update_layout(**_layout(barmode="group", yaxis_title="steerable / traditional (protocol area)",
                                   height=380, legend={"orientation": "h", "y": 1.1}))
    return figure


def run_label(record: dict, several_seeds: bool) -> str:
    label = f"{record['anatomy']} / {record['fiber']}"
    return f"{label} / seed {record['seed']}" if several_seeds else label


def extrapolated_curve(record: dict, factors: Sequence[float] = (1, 1.5, 2, 3, 4, 6, 8)) -> dict | None:
    """The run's discovery-rate extrapolation (analysis.coverage_estimate) from its N
    configurations to 8 N: configs, the central area and the band of its exponent range
    [cm2]; None where the run has none."""
    found = (record.get("estimate") or {}).get("extrapolation")
    if not found:
        return None
    n, area, rate = record["configs"], record["estimate"]["witnessed_cm2"], found["discovery_rate_cm2_per_config"]

    def at(k: float, a: float) -> float:
        return area + rate * n * (math.log(k) if abs(1.0 - a) < 1e-9 else (k ** (1.0 - a) - 1.0) / (1.0 - a))

    low_a, high_a = found["decay_exponent_range"]
    return {"configs": [k * n for k in factors], "area": [at(k, found["decay_exponent"]) for k in factors],
            "high": [at(k, low_a) for k in factors], "low": [at(k, high_a) for k in factors]}


def convergence_figure(runs: Sequence[dict], protocol: str, several_seeds: bool) -> go.Figure | None:
    """Per run, the protocol's area against the configurations so far (its checkpoints,
    or the stages of a converging run, and its end) and, dashed with a band, where its
    discovery rate leads to 8 times as many; None where no run has any of these."""
    figure = go.Figure()
    for record in runs:
        label = run_label(record, several_seeds)
        stages = (record.get("until_converged") or {}).get("stages") or []
        points = ([(p["configs"], p[f"{protocol}_cm2"]) for p in record.get("convergence") or []]
                  or [(s["configs"], s["area_cm2"]) for s in stages] or [(record["configs"], record["area_cm2"])])
        figure.add_scatter(x=[p[0] for p in points], y=[p[1] for p in points], mode="lines+markers", name=label)
        curve = extrapolated_curve(record)
        if curve is not None:
            figure.add_scatter(x=curve["configs"] + curve["configs"][::-1], y=curve["high"] + curve["low"][::-1],
                               fill="toself", mode="lines", line={"width": 0}, opacity=0.2, showlegend=False,
                               hoverinfo="skip", name=f"{label}: band")
            figure.add_scatter(x=curve["configs"], y=curve["area"], mode="lines", line={"dash": "dash"},
                               name=f"{label}: extrapolated")
    if not figure.data:
        return None
    figure.update_layout(**_layout(xaxis_title="configurations", yaxis_title=f"{protocol} area [cm2]", height=380,
                                   xaxis_type="log"))
    return figure


def rejection_figure(runs: Sequence[dict], several_seeds: bool) -> go.Figure:
    """Per run, the sampler's accepted configurations and its rejections by reason,
    stacked: together the attempts."""
    labels = [run_label(r, several_seeds) for r in runs]
    figure = go.Figure()
    figure.add_bar(x=labels, y=[r["configs"] for r in runs], name="accepted")
    reasons = list(dict.fromkeys(k for r in runs for k in r.get("rejections", {})))
    for reason in reasons:
        figure.add_bar(x=labels, y=[r.get("rejections", {}).get(reason, 0) for r in runs], name=reason)
    figure.update_layout(**_layout(barmode="stack", yaxis_title="sampled configurations", height=380))
    return figure


def _colour_scale() -> list:
    """A step colour scale over states 0, 1, 2 (cmin 0, cmax 2)."""
    scale = []
    for state, colour in enumerate(STATE_COLOURS):
        scale += [[state / 3.0, colour], [(state + 1) / 3.0, colour]]
    return scale


def index_dtype(vertices: int):
    """The smallest unsigned integer type that indexes `vertices` vertices."""
    return np.uint16 if vertices <= np.iinfo(np.uint16).max else np.uint32


def pose_arrows(pairs: Sequence[tuple[np.ndarray, np.ndarray]], length_mm: float = 8.0, shaft_mm: float = 0.4,
                head_mm: float = 1.2, head_length_mm: float = 2.5, sides: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Closed arrows [mm] for (point [m], direction) pairs: `length_mm` long, ending at
    the point and pointing along the direction, a shaft of radius `shaft_mm` and a cone
    head; vertices (V, 3) float32 and faces (F, 3) of `index_dtype` (both empty without
    pairs).
    Drawn as a mesh, not a 3D line, so the view needs one plotly trace type (mesh3d):
    a scatter3d trace cost the first opening 0.25-0.4 s for its module and shaders."""
    ring_angles = np.linspace(0.0, 2.0 * np.pi, sides, endpoint=False)
    s, t = np.arange(sides), (np.arange(sides) + 1) % sides
    # rings: 0 shaft tail, 1 shaft end, 2 head base; then the tip and the tail's centre
    tip, tail = 3 * sides, 3 * sides + 1
    template = np.concatenate([np.stack([s, t, sides + t], 1), np.stack([s, sides + t, sides + s], 1),
                               np.stack([sides + s, sides + t, 2 * sides + t], 1),
                               np.stack([sides + s, 2 * sides + t, 2 * sides + s], 1),
                               np.stack([2 * sides + s, 2 * sides + t, np.full(sides, tip)], 1),
                               np.stack([t, s, np.full(sides, tail)], 1)])
    vertices, faces = [], []
    for index, (point, direction) in enumerate(pairs):
        end = np.asarray(point, dtype=float) * 1e3
        axis = np.asarray(direction, dtype=float)
        axis = axis / np.linalg.norm(axis)
        side = perpendicular(axis)
        ring = np.outer(np.cos(ring_angles), side) + np.outer(np.sin(ring_angles), np.cross(axis, side))
        neck = end - head_length_mm * axis
        vertices.append(np.vstack([end - length_mm * axis + shaft_mm * ring, neck + shaft_mm * ring,
                                   neck + head_mm * ring, end, end - length_mm * axis]))
        faces.append(template + index * (3 * sides + 2))
    if not vertices:
        return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint16)
    vertices = np.vstack(vertices).astype(np.float32)
    return vertices, np.vstack(faces).astype(index_dtype(len(vertices)))


def tissue_map_figure(meshes: Sequence[PageMesh], names: Sequence[str],
                      poses: Sequence[Sequence[tuple[np.ndarray, np.ndarray]]], pose_name: str = "entry pose"
                      ) -> go.Figure:
    """Three traces per anatomy (the first anatomy's visible): the whole tissue,
    translucent, so that the inside of the airway shows; the faces its first run
    reached, opaque and coloured by state; its poses, `poses[i]` (point, unit direction)
    pairs [m], each drawn as an 8 mm arrow ending at the point (the endoscope's entry
    pose, or a phantom experiment's tip poses), named `pose_name` in the legend."""
    figure = go.Figure()
    for index, (mesh, name, pairs) in enumerate(zip(meshes, names, poses)):
        mm = (mesh.vertices * 1e3).astype(np.float32)
        dtype = index_dtype(len(mm))
        faces = mesh.faces.astype(dtype)
        shown = index == 0
        figure.add_mesh3d(x=mm[:, 0], y=mm[:, 1], z=mm[:, 2], i=faces[:, 0], j=faces[:, 1], k=faces[:, 2],
                          color=STATE_COLOURS[0], opacity=0.3, name=f"{name}: tissue", visible=shown,
                          hoverinfo="skip", flatshading=True, showlegend=True,
                          lighting={"ambient": 0.8, "diffuse": 0.4, "specular": 0.0})
        reached, states = mesh.reached(0)
        reached = reached.astype(dtype)
        figure.add_mesh3d(x=mm[:, 0], y=mm[:, 1], z=mm[:, 2], i=reached[:, 0], j=reached[:, 1], k=reached[:, 2],
                          intensity=states, intensitymode="cell", cmin=0, cmax=2, colorscale=_colour_scale(),
                          name=f"{name}: reached", visible=shown, hoverinfo="skip", flatshading=True,
                          lighting={"ambient": 0.7, "diffuse": 0.5, "specular": 0.1},
                          colorbar={"tickvals": [1 / 3, 1, 5 / 3], "ticktext": list(STATE_NAMES),
                                    "len": 0.5, "thickness": 14})
        arrows, arrow_faces = pose_arrows(pairs)
        figure.add_mesh3d(x=arrows[:, 0], y=arrows[:, 1], z=arrows[:, 2], i=arrow_faces[:, 0],
                          j=arrow_faces[:, 1], k=arrow_faces[:, 2], color=POSE_COLOUR, name=pose_name,
                          visible=shown, hoverinfo="name", flatshading=True, showlegend=bool(pairs),
                          lighting={"ambient": 0.6, "diffuse": 0.6, "specular": 0.2})
    figure.update_layout(**_layout(height=620, margin={"l": 0, "r": 0, "t": 10, "b": 0}, showlegend=True,
                                   legend={"x": 0, "y": 1},
                                   scene={"aspectmode": "data", "xaxis_title": "x [mm]", "yaxis_title": "y [mm]",
                                          "zaxis_title": "z [mm]"}))
    return figure


def sweep_parameter_figure(document: dict, key: str) -> go.Figure:
    """Mean objective against one swept key, a line per fiber (other keys averaged
    over), error bars the standard deviation over the designs' anatomies and seeds; each
    point carries its design label (customdata) for the page's links."""
    objective = document["objective"]
    swept = {d["label"]: d["swept"].get(key) for d in document["designs"]}
    figure = go.Figure()
    for fiber, entry in document["per_design"].items():
        points = sorted((p for p in entry["points"] if swept.get(p["design"]) is not None),
                        key=lambda p: (swept[p["design"]], p["design"]))
        figure.add_scatter(x=[swept[p["design"]] for p in points], y=[p["mean"] for p in points],
                           error_y={"type": "data", "array": [p["std"] for p in points]}, mode="markers",
                           name=fiber, customdata=[p["design"] for p in points],
                           hovertemplate="%{customdata}<br>%{y:.3f} cm2<extra>" + fiber + "</extra>")
    figure.update_layout(**_layout(xaxis_title=key, yaxis_title=f"{objective} [cm2]", height=360))
    return figure


def pareto_figure(document: dict) -> go.Figure:
    """Mean objective against the mechanical cost per fiber; the front's designs marked
    and joined, the dominated ones grey; customdata the design label."""
    cost, objective = document["mechanical_cost"], document["objective"]
    figure = go.Figure()
    for fiber, entry in document["per_design"].items():
        front = set(entry["front"])
        dominated = [p for p in entry["points"] if p["design"] not in front]
        best = sorted((p for p in entry["points"] if p["design"] in front), key=lambda p: (p["cost"], p["design"]))
        for points, name, style in ((dominated, f"{fiber}: dominated", {"color": "lightgrey", "size": 9}),
                                    (best, f"{fiber}: Pareto front", {"size": 12})):
            if points:
                figure.add_scatter(x=[p["cost"] for p in points], y=[p["mean"] for p in points],
                                   mode="markers" if points is dominated else "lines+markers", name=name,
                                   marker=style, customdata=[p["design"] for p in points],
                                   hovertemplate="%{customdata}<br>%{y:.3f} cm2, %{x:.3g}<extra></extra>")
    figure.update_layout(**_layout(xaxis_title=cost, yaxis_title=f"{objective} [cm2], mean", height=400))
    return figure
