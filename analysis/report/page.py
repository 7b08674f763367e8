"""The HTML of the design-review page: a self-contained file that opens from disk with
no network. plotly.js is inlined once in the head: not pip plotly's full 4.8 MB bundle
but `assets/plotly-report.min.js` (1.7 MB), plotly.js's core with only the trace types
the page draws (scatter, bar, mesh3d; built by tools/plotly-bundle), which a fresh
browser parses and sets up 0.6-0.8 s sooner (docs/guides/review-page.md). Each figure
is a div with a fixed id (so the same results give the same bytes); tables carry their exact values in
`data-value` for sorting and checking. The only hand-written JavaScript is the glue
below: the 3D views' pixel ratio, sorting a table by a header click, switching the
tissue map's run, and a sweep plot's point click (or a table row's "map" link) showing
its design's map and row."""

from __future__ import annotations

import base64
from collections.abc import Sequence
from dataclasses import dataclass
import functools
import hashlib
import html
from importlib import resources
import json

import numpy as np
import plotly.io as pio

from larynx_sim.models.errors import InternalError

PLOT_CONFIG = {"displaylogo": False, "responsive": True}
TISSUE_MAP_ID = "tissue-map"
PLOTLY_BUNDLE = "plotly-report"  # assets/plotly-report.min.js and its manifest, plotly-report.json

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 1.5em auto; max-width: 1200px; padding: 0 1em; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 2em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; font-size: 0.85em; margin: 0.5em 0; }
th, td { border: 1px solid #ddd; padding: 3px 7px; text-align: right; }
td.text, th.text { text-align: left; white-space: nowrap; }
table.sortable th { cursor: pointer; background: #f3f3f3; }
th[data-order=asc]::after { content: " \\25b2"; } th[data-order=desc]::after { content: " \\25bc"; }
tr:target { background: #fff3b0; }
.note { color: #666; font-size: 0.9em; }
.runs button { margin: 2px; padding: 4px 9px; border: 1px solid #888; background: #fff; border-radius: 3px; }
.runs button.active { background: #2a6; color: #fff; }
.gallery figure { display: inline-block; margin: 4px; vertical-align: top; }
.gallery img, .gallery video { max-width: 380px; border: 1px solid #ccc; }
.gallery figcaption { font-size: 0.8em; color: #555; }
div.wide { overflow-x: auto; }
pre { white-space: pre-wrap; background: #f7f7f7; padding: 0.6em; font-size: 0.85em; overflow-x: auto; }
footer { margin-top: 3em; font-size: 0.85em; color: #555; }
"""

# plotly draws 3D views at twice the screen's resolution (plotGlPixelRatio 2, meant for
# image export): four times the pixels for software WebGL to fill. The screen's own pixel
# ratio (2 on a HiDPI screen, so as sharp as before there) saves 0.35-0.6 s of a first
# opening on a plain screen; the cost: the modebar's PNG of a 3D view is at screen
# resolution there.
_GLUE = """
Plotly.setPlotConfig({plotGlPixelRatio: Math.min(2, Math.max(1, window.devicePixelRatio || 1))});
function larynxSort(th) {
  const body = th.closest('table').tBodies[0], col = th.cellIndex, asc = th.dataset.order !== 'asc';
  th.closest('tr').querySelectorAll('th').forEach(h => delete h.dataset.order);
  th.dataset.order = asc ? 'asc' : 'desc';
  const rows = Array.from(body.rows), num = v => (v === '' ? NaN : Number(v));
  rows.sort((a, b) => {
    const x = a.cells[col].dataset.value, y = b.cells[col].dataset.value, nx = num(x), ny = num(y);
    const c = (isNaN(nx) || isNaN(ny)) ? x.localeCompare(y) : nx - ny;
    return asc ? c : -c;
  });
  rows.forEach(r => body.appendChild(r));
}
const larynxBytes = s => Uint8Array.from(atob(s), c => c.charCodeAt(0));
function larynxArray(v) {
  if (!v || v.bdata === undefined) { return v; }
  const types = {u1: Uint8Array, u2: Uint16Array, u4: Uint32Array, i4: Int32Array};
  const raw = typeof v.bdata === 'string' ? larynxBytes(v.bdata).buffer : v.bdata;
  return new types[v.dtype](raw);
}
function larynxShowRun(button) {
  const div = document.getElementById('tissue-map'), run = JSON.parse(button.dataset.run);
  const tissue = div.data[3 * run.anatomy], states = larynxBytes(run.states);
  const all = ['i', 'j', 'k'].map(c => larynxArray(tissue[c]));
  const keep = [];
  states.forEach((s, f) => { if (s > 0) { keep.push(f); } });
  const pick = a => Uint32Array.from(keep, f => a[f]);
  const visible = Array.from({length: 3 * run.anatomies}, (_, t) => Math.floor(t / 3) === run.anatomy);
  Plotly.restyle(div, {i: [pick(all[0])], j: [pick(all[1])], k: [pick(all[2])],
                       intensity: [Uint8Array.from(keep, f => states[f])]}, [3 * run.anatomy + 1]);
  Plotly.restyle(div, {visible: visible});
  button.parentNode.querySelectorAll('button').forEach(b => b.classList.toggle('active', b === button));
}
function larynxShowMap(buttonId) {
  const button = document.getElementById(buttonId);
  if (!button) { return false; }
  larynxShowRun(button);
  document.getElementById('tissue').scrollIntoView();
  return false;
}
function larynxLinkPoints(divId, anchors, maps) {
  document.getElementById(divId).on('plotly_click', e => {
    const design = e.points[0].customdata, id = anchors[design];
    if (id) { location.hash = id; }
    if (maps && maps[design]) { larynxShowMap(maps[design]); }
  });
}
"""


@dataclass(frozen=True)
class Cell:
    """A table cell: the text shown and the exact value sorted on and checked."""

    text: str
    value: object = None
    link: str | None = None
    map_button: str | None = None  # the link shows this tissue-map button's map (larynxShowMap)

    def html(self) -> str:
        value = self.text if self.value is None else self.value
        numeric = isinstance(value, (int, float)) and not isinstance(value, bool)
        body = html.escape(self.text)
        if self.map_button:
            body = (f'<a href="#tissue" data-map="{html.escape(self.map_button)}" '
                    f'onclick="return larynxShowMap(this.dataset.map)">{body}</a>')
        elif self.link:
            body = f'<a href="{html.escape(self.link)}">{body}</a>'
        kind = "" if numeric else ' class="text"'
        return f'<td{kind} data-value="{html.escape(str(value))}">{body}</td>'


def table(headers: Sequence[str], rows: Sequence[Sequence[Cell]], table_id: str,
          row_ids: Sequence[str] | None = None, sortable: bool = True) -> str:
    """An HTML table; sortable by a header click (the cells' values, numbers as numbers)."""
    click = ' onclick="larynxSort(this)"' if sortable else ""
    head = "".join(f"<th{click}>{html.escape(h)}</th>" for h in headers)
    body = []
    for index, row in enumerate(rows):
        row_id = f' id="{html.escape(row_ids[index])}"' if row_ids else ""
        body.append(f"<tr{row_id}>" + "".join(cell.html() for cell in row) + "</tr>")
    kind = ' class="sortable"' if sortable else ""
    return (f'<div class="wide"><table id="{html.escape(table_id)}"{kind}><thead><tr>{head}</tr></thead>'
            f'<tbody>{"".join(body)}</tbody></table></div>')


@functools.cache
def plotly_bundle() -> tuple[str, frozenset[str]]:
    """The page's plotly.js and the trace types it holds, checked against its manifest
    (a missing or altered file is our failure: the install is broken)."""
    assets = resources.files("larynx_sim.analysis") / "assets"
    try:
        manifest = json.loads((assets / f"{PLOTLY_BUNDLE}.json").read_text(encoding="utf-8"))
        code = (assets / f"{PLOTLY_BUNDLE}.min.js").read_bytes()
        sha256, traces = manifest["sha256"], frozenset(manifest["traces"])
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise InternalError(f"the review page's plotly.js ({PLOTLY_BUNDLE}.min.js and .json) cannot be read: "
                            f"{error!r}; reinstall larynx-sim") from None
    if hashlib.sha256(code).hexdigest() != sha256:
        raise InternalError(f"the review page's plotly.js ({PLOTLY_BUNDLE}.min.js) does not match its manifest "
                            f"(sha256): rebuild it with tools/plotly-bundle or reinstall larynx-sim")
    return code.decode(), traces


def figure(fig, div_id: str) -> str:
    """A plotly figure as a div with a fixed id (plotly.js comes once, from the head);
    a trace type the page's plotly.js lacks is refused (it would draw nothing)."""
    missing = sorted({trace.type for trace in fig.data} - plotly_bundle()[1])
    if missing:
        raise InternalError(f"the review page's plotly.js has no {', '.join(missing)} trace: add it to TRACES in "
                            f"tools/plotly-bundle/build.js and rebuild")
    return pio.to_html(fig, full_html=False, include_plotlyjs=False, div_id=div_id, config=PLOT_CONFIG,
                       validate=False)


def note(text: str) -> str:
    return f'<p class="note">{html.escape(text)}</p>'


def _b64(array: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(array).tobytes()).decode()


def run_button_id(index: int) -> str:
    return f"map-{index}"


def run_buttons(labels: Sequence[str], traces: Sequence[int], states: Sequence[np.ndarray], anatomies: int) -> str:
    """One button per run of the tissue map (the first active; ids `run_button_id`). A
    click shows the run's anatomy (traces 3a .. 3a + 2 of the figure) and puts the faces
    its states (one uint8 per face of the anatomy's page mesh, base64) mark reached in
    the reached trace, taking the faces from the anatomy's tissue trace."""
    buttons = []
    for index, (label, trace, row) in enumerate(zip(labels, traces, states)):
        data = {"anatomy": trace, "anatomies": anatomies, "states": _b64(np.asarray(row, dtype=np.uint8))}
        active = ' class="active"' if index == 0 else ""
        buttons.append(f'<button id="{run_button_id(index)}"{active} '
                       f"data-run='{html.escape(json.dumps(data), quote=True)}' "
                       f'onclick="larynxShowRun(this)">{html.escape(label)}</button>')
    return f'<div class="runs" id="tissue-map-runs">{"".join(buttons)}</div>'


def link_points(div_id: str, anchors: dict[str, str], maps: dict[str, str] | None = None) -> str:
    """The script that makes a click on a point of `div_id` jump to its design's row
    and, where `maps` names a tissue-map button for the design, show that map."""
    return (f"<script>larynxLinkPoints({json.dumps(div_id)}, {json.dumps(anchors, sort_keys=True)}, "
            f"{json.dumps(maps or {}, sort_keys=True)});</script>")


def media(items: Sequence[tuple[str, str, str | None]]) -> str:
    """Videos and stills beside the page: (relative path, 'video' or 'image', a note or
    None), each shown inline with its path."""
    parts = []
    for path, kind, remark in items:
        src = html.escape(path)
        element = (f'<video controls preload="metadata" src="{src}"></video>' if kind == "video"
                   else f'<img src="{src}" alt="{src}">')
        caption = html.escape(path) + (f" ({html.escape(remark)})" if remark else "")
        parts.append(f'<figure>{element}<figcaption>{caption}</figcaption></figure>')
    return f'<div class="gallery">{"".join(parts)}</div>'


def section(title: str, *parts: str, section_id: str | None = None) -> str:
    anchor = f' id="{html.escape(section_id)}"' if section_id else ""
    return f"<section{anchor}><h2>{html.escape(title)}</h2>{''.join(parts)}</section>"


def pre(text: str) -> str:
    return f"<pre>{html.escape(text)}</pre>"


def footer(parameters: dict, versions: dict) -> str:
    """Parameters, versions and the git revision (with its dirty flag) at the foot."""
    revision = versions.get("git_revision")
    if revision:
        git = f"git {revision.get('commit', '?')}" + (" (dirty: uncommitted changes)" if revision.get("dirty") else "")
    else:
        git = "git revision: none (not run from a checkout)"
    shown = ", ".join(f"{k} {v}" for k, v in versions.items() if k != "git_revision")
    lines = "\n".join(f"{key}: {json.dumps(value, sort_keys=True)}" for key, value in parameters.items())
    return (f"<footer><h2>Parameters</h2>{pre(lines)}"
            f'<p id="versions">versions: {html.escape(shown)}</p><p id="git-revision">{html.escape(git)}</p>'
            f"</footer>")


def page(title: str, subtitle: str, body: Sequence[str]) -> str:
    """The whole page, plotly.js (the page's bundle) inline once."""
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{html.escape(title)}</title><style>{_STYLE}</style>"
            f'<script type="text/javascript">{plotly_bundle()[0]}</script><script>{_GLUE}</script></head>'
            f"<body><h1>{html.escape(title)}</h1>{note(subtitle)}{''.join(body)}</body></html>\n")
