"""Coverage results as the JSON document, the CSV rows and the paper-style table.

A run record holds all three areas of one run (laser-reached, paper, strict; cm2, in
total and per region) and `area_cm2`, the run's protocol's. The summary groups runs by
anatomy and fiber and gives, per area and region, the mean and the sample standard
deviation over seeds (0 for one seed).
"""

from __future__ import annotations

import math

import numpy as np

from larynx_sim.analysis.seed_statistics import mean_std_interval
from larynx_sim.analysis.tables import format_table
from larynx_sim.models.endoscope.instrument_choice import instrument_order, parse_instrument

MEASURES = ("laser", "paper", "strict")
RUN_COLUMNS = ["anatomy", "fiber", "protocol", "configs", "rays_per_config", "seed", "area_cm2", "laser_cm2",
               "paper_cm2", "strict_cm2", "scored_area_cm2", "faces_covered", "attempts"]
SUMMARY_COLUMNS = ["anatomy", "fiber", "region", "protocol", "seeds", "area_cm2_mean", "area_cm2_std", "area_cm2_ci95",
                   "laser_cm2_mean", "laser_cm2_std", "paper_cm2_mean", "paper_cm2_std", "strict_cm2_mean",
                   "strict_cm2_std", "scored_area_cm2"]


def run_record(run, areas: dict[str, dict], checkpoints: dict[int, dict[str, dict]] | None = None,
               estimate: dict | None = None) -> dict:
    """One entry of `runs`: what ran, the three areas (cm2, `areas[measure]` from
    analysis.coverage_map.coverage_areas), per region, the protocol's area as an estimate
    (analysis.coverage_estimate.estimate_record) and the timings (keys end in _s)."""
    job = run.job
    protocol = job.params.protocol
    headline = areas[protocol]
    record = {
        "anatomy": run.anatomy_name,
        "anatomy_source": job.description.anatomy,
        "fiber": parse_instrument(job.description.instrument).name,
        "protocol": protocol,
        "configs": len(run.q),
        "rays_per_config": job.params.rays,
        "seed": job.params.seed,
        "beam_cone_deg": round(math.degrees(run.beam_cone), 6),
        "area_cm2": round(headline["area_cm2"], 6),
        **{f"{m}_cm2": round(areas[m]["area_cm2"], 6) for m in MEASURES},
        "scored_area_cm2": round(headline["scored_area_cm2"], 6),
        "faces_covered": int(headline["faces_reached"]),
        "attempts": int(run.attempts),
        "regions": {name: {**{f"{m}_cm2": round(areas[m]["regions"][name]["area_cm2"], 6) for m in MEASURES},
                           "area_cm2": round(values["area_cm2"], 6),
                           "scored_area_cm2": round(values["scored_area_cm2"], 6)}
                    for name, values in headline["regions"].items()},
        "rejections": {k: int(v) for k, v in sorted(run.rejections.items())},
    }
    if estimate is not None:
        record["estimate"] = estimate
    if getattr(run, "growth", None) is not None:
        record["until_converged"] = run.growth
    if checkpoints:
        record["convergence"] = [{"configs": n, **{f"{m}_cm2": round(values[m]["area_cm2"], 6) for m in MEASURES}}
                                 for n, values in sorted(checkpoints.items())]
    record.update({key: round(value, 3) for key, value in run.timings.items()})
    return record


def _mean_std(values: list[float]) -> tuple[float, float]:
    arr = np.asarray(values, dtype=float)
    return float(arr.mean()), float(arr.std(ddof=1)) if len(arr) > 1 else 0.0


def _estimate_over_seeds(runs: list[dict]) -> dict | None:
    """The discovery-rate extrapolation's asymptote over seeds: one seed's own interval,
    or the mean and t-interval of several; None where a run has none."""
    found = [(r.get("estimate") or {}).get("extrapolation") or {} for r in runs]
    asymptotes = [f.get("asymptote_cm2") for f in found]
    if not runs or any(a is None for a in asymptotes):
        return None
    if len(runs) == 1:
        return {"asymptote_cm2": asymptotes[0], "asymptote_interval_cm2": found[0]["asymptote_interval_cm2"]}
    over = mean_std_interval(asymptotes)
    return {"asymptote_cm2": over["mean"], "asymptote_interval_cm2": over["ci95"]}


def summarize(records: list[dict]) -> list[dict]:
    """Per anatomy, fiber and region (None: the whole surface), the mean and standard
    deviation over the runs' seeds of every area, in the order runs first appear."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for r in records:
        groups.setdefault((r["anatomy"], r["fiber"]), []).append(r)
    rows = []
    for (anatomy, fiber), runs in groups.items():
        for region in [None] + list(runs[0]["regions"]):
            pick = (lambda r, k: r[k]) if region is None else (lambda r, k: r["regions"][region][k])
            row = {"anatomy": anatomy, "fiber": fiber, "region": region, "protocol": runs[0]["protocol"],
                   "seeds": [r["seed"] for r in runs]}
            for key in ("area", "laser", "paper", "strict"):
                mean, std = _mean_std([pick(r, f"{key}_cm2") for r in runs])
                row[f"{key}_cm2_mean"], row[f"{key}_cm2_std"] = round(mean, 6), round(std, 6)
            row["area_cm2_ci95"] = mean_std_interval([pick(r, "area_cm2") for r in runs])["ci95"]
            row["scored_area_cm2"] = pick(runs[0], "scored_area_cm2")
            if region is None:
                row["estimate"] = _estimate_over_seeds(runs)
            rows.append(row)
    return rows


def summary_csv_rows(summary: list[dict]) -> list[dict]:
    """The summary as flat CSV rows (region "" for the whole surface, seeds joined by ;)."""
    def flat(row: dict) -> dict:
        ci = row["area_cm2_ci95"]
        out = {**row, "region": row["region"] or "", "seeds": ";".join(map(str, row["seeds"])),
               "area_cm2_ci95": "" if ci is None else f"{ci[0]};{ci[1]}"}
        out.pop("estimate", None)
        return out

    return [flat(row) for row in summary]


def _estimate_cell(estimate: dict | None) -> str:
    if not estimate:
        return "-"
    interval = estimate["asymptote_interval_cm2"]
    if interval is None:
        return f"{estimate['asymptote_cm2']:.2f}"
    high = "open" if interval[1] is None else f"{interval[1]:.2f}"
    return f"{estimate['asymptote_cm2']:.2f} [{interval[0]:.2f}, {high}]"


def coverage_table(summary: list[dict]) -> str:
    """Rows: anatomy (then its regions); columns: each fiber's cm2 under the protocol
    (traditional, angled by angle, steerable; mean +- std over seeds where there are
    several), the laser-reached and the other protocol's areas, the scored area, the
    steerable/traditional ratio (where both ran)."""
    cells: dict[tuple[str, str | None], dict[str, dict]] = {}
    for row in summary:
        cells.setdefault((row["anatomy"], row["region"]), {})[row["fiber"]] = row
    fibers = sorted({f for c in cells.values() for f in c}, key=instrument_order)
    protocol = summary[0]["protocol"] if summary else "paper"
    other = "strict" if protocol == "paper" else "paper"
    several = any(len(row["seeds"]) > 1 for row in summary)
    headers = (["anatomy / region"] + [f"{f}_cm2" for f in fibers] + [f"{f}_estimate_cm2" for f in fibers]
               + [f"{f}_laser_cm2" for f in fibers] + [f"{f}_{other}_cm2" for f in fibers] + ["scored_cm2"])
    ratio = {"traditional", "steerable"} <= set(fibers)
    if ratio:
        headers.append("steerable/traditional")
    lines = []
    for (anatomy, region), runs in cells.items():
        label = anatomy if region is None else f"  {region}"
        row = [label]
        for key in ("area", "estimate", "laser", other):
            for f in fibers:
                r = runs.get(f)
                if r is None:
                    row.append("-")
                elif key == "estimate":
                    row.append(_estimate_cell(r.get("estimate")))
                elif several and key == "area":
                    ci = r["area_cm2_ci95"]
                    row.append(f"{r['area_cm2_mean']:.2f} +- {r['area_cm2_std']:.2f} [{ci[0]:.2f}, {ci[1]:.2f}]")
                else:
                    row.append(f"{r[f'{key}_cm2_mean']:.2f}")
        row.append(f"{next(iter(runs.values()))['scored_area_cm2']:.2f}")
        if ratio:
            trad, steer = runs.get("traditional"), runs.get("steerable")
            ok = trad is not None and steer is not None and trad["area_cm2_mean"] > 0
            row.append(f"{steer['area_cm2_mean'] / trad['area_cm2_mean']:.2f}x" if ok else "-")
        lines.append(row)
    title = f"protocol: {protocol}" + (f" (mean +- std [95 % t-interval] over {len(summary[0]['seeds'])} seeds)"
                                       if several else "")
    title += ("\nestimate: the area the run's discovery rate leads to, with its interval (analysis.coverage_estimate); "
              "the areas before it are witnessed, a lower bound")
    return title + "\n" + format_table(headers, lines)
