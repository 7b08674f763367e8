"""`larynx-sim report DIR`: the design-review page of a results folder (sim.review.page)."""

from __future__ import annotations

import argparse

from larynx_sim.analysis.report.params import MAX_FACES, MAX_FACES_RANGE, REPORT_FILE


def cmd_report(args: argparse.Namespace) -> int:
    from larynx_sim.sim.review.page import write_report

    result = write_report(args.folder, max_faces=args.max_faces)
    for line in result.notes:
        print(f"note: {line}")
    print(f"wrote {result.path} ({result.kind} page, {result.size / 1e6:.1f} MB; open it in a browser, "
          f"no network needed)")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "report", help="write DIR/report.html: the design-review page of a coverage, sweep or phantom folder",
        description=f"Write DIR/{REPORT_FILE}, one self-contained page (plotly.js inside, works offline) of a results "
                    "folder: for coverage, the table per anatomy, fiber and region, the steerable/traditional "
                    "ratio, the convergence, the sampler's rejections and an interactive 3D tissue map of each "
                    "run; for a sweep, the sortable design table, the parameter plots and the Pareto front "
                    "linked to each design's TOML (written to DIR/designs/); for a phantom experiment, the "
                    "tissue reached and its map. Videos and stills in DIR play inline. `coverage` and `sweep` "
                    "write it themselves unless --no-report.")
    p.add_argument("folder", metavar="DIR", help="a results folder (holds coverage.json, sweep.json or phantom.json)")
    p.add_argument("--max-faces", type=int, default=MAX_FACES,
                   help=f"faces per anatomy on the 3D view; larger maps are decimated by vertex clustering "
                        f"(default {MAX_FACES}, in [{MAX_FACES_RANGE[0]}, {MAX_FACES_RANGE[1]}])")
    p.set_defaults(handler=cmd_report)
