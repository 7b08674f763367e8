"""The PNG plots of a design study (sim.studies.sweep writes them into its folder), from its
sweep.json document: `coverage_vs_<key>.png`, the mean objective over anatomies and seeds
against each swept key (error bars their standard deviation), and `pareto_<fiber
slug>.png`, the mean objective against the mechanical cost (tendon force at closure [N];
the front in colour, dominated designs grey). matplotlib's Agg canvas, no pyplot state."""

from __future__ import annotations

import math
from pathlib import Path

from larynx_sim.models.endoscope.instrument_choice import parse_instrument
from larynx_sim.models.files.atomic_files import atomic_path


def _figure():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(6.0, 4.0), dpi=100)
    FigureCanvasAgg(figure)
    return figure, figure.add_subplot()


def _save(figure, path: Path) -> None:
    figure.tight_layout()
    with atomic_path(path) as tmp:
        figure.savefig(tmp, format="png", metadata={"Software": None})


def _parameter_plot(document: dict, key: str, path: Path) -> None:
    """Mean objective over anatomies and seeds against one swept key, per fiber."""
    figure, ax = _figure()
    swept = {d["label"]: d["swept"].get(key) for d in document["designs"]}
    values = [v for v in swept.values() if v is not None]
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
    categories = list(dict.fromkeys(map(str, values)))
    for fiber, entry in document["per_design"].items():
        points = sorted(((swept[p["design"]] if numeric else categories.index(str(swept[p["design"]])),
                          p["mean"], p["std"]) for p in entry["points"] if swept[p["design"]] is not None))
        if points:
            x, y, e = zip(*points)
            ax.errorbar(x, y, yerr=e, marker="o", capsize=3, label=fiber)
    if not numeric:
        ax.set_xticks(range(len(categories)), categories)
    elif all(isinstance(v, int) for v in values):
        from matplotlib.ticker import MaxNLocator

        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel(key)
    ax.set_ylabel(f"{document['objective']} [cm2] (mean +- std, anatomies and seeds)")
    ax.legend(loc="best")
    _save(figure, path)


def _pareto_plot(document: dict, fiber: str, path: Path) -> None:
    """Mean objective against the mechanical cost; the front in colour, the rest grey."""
    figure, ax = _figure()
    entry = document["per_design"][fiber]
    front = set(entry["front"])
    ranked = [p for p in entry["points"] if p["cost"] is not None and math.isfinite(p["cost"])]
    grey = [p for p in ranked if p["design"] not in front]
    if grey:
        ax.scatter([p["cost"] for p in grey], [p["mean"] for p in grey], color="0.7", label="dominated")
    best = sorted((p for p in ranked if p["design"] in front), key=lambda p: p["cost"])
    if best:
        ax.plot([p["cost"] for p in best], [p["mean"] for p in best], "o-", color="tab:red", label="Pareto front")
        for p in best:
            ax.annotate(p["design"], (p["cost"], p["mean"]), fontsize=7, xytext=(3, 3), textcoords="offset points")
    ax.set_xlabel(f"{document['mechanical_cost']} (tendon force at closure) [N]")
    ax.set_ylabel(f"{document['objective']} mean [cm2]")
    ax.set_title(f"{fiber} fiber")
    ax.legend(loc="best")
    _save(figure, path)


def write_plots(folder: Path, document: dict) -> None:
    """The PNGs `document['plots']` names, into `folder`."""
    keys = document["study"]["swept_keys"]
    names = document["plots"]
    for key, name in zip(keys, names):
        _parameter_plot(document, key, folder / name)
    fiber_of_slug = {parse_instrument(f).slug: f for f in document["per_design"]}
    for name in names[len(keys):]:
        _pareto_plot(document, fiber_of_slug[name[len("pareto_"):-len(".png")]], folder / name)
