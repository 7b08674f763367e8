"""The design-review page (sim.review.page, analysis.report_*): what it holds, from small
real coverage, sweep and phantom folders, and the coverage page in headless Chromium."""

from html.parser import HTMLParser
import json
from pathlib import Path
import re
import shutil

import cv2
import numpy as np
import pytest

from larynx_sim.analysis.report import page as report_page
from larynx_sim.analysis.report.figures import pose_arrows
from larynx_sim.analysis.report.mesh import REACHED_AND_SEEN, REACHED_ONLY, UNREACHED, decimate, face_states
from larynx_sim.analysis.report.page import plotly_bundle
from larynx_sim.analysis.report.sections import coverage_body
from larynx_sim.models.errors import InternalError
from larynx_sim.models.sheath.design_file import load_design
from larynx_sim.sim.cli.main import main
from larynx_sim.sim.render.video import write_video
from larynx_sim.sim.review.browser import HeadlessChromium, find_chromium
from larynx_sim.sim.review.page import find_media, report_html, write_report
from tests.paths import ROOT

SMALL = ["--configs", "100", "--rays", "30", "--quiet"]


class Tables(HTMLParser):
    """Every table of a page: per table id, its rows of (text, data-value) cells."""

    def __init__(self):
        super().__init__()
        self.tables, self._table, self._cell = {}, None, None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "table":
            self._table = self.tables.setdefault(attrs.get("id"), [])
        elif tag == "tr" and self._table is not None:
            self._table.append([])
        elif tag == "td" and self._table is not None:
            self._cell = ["", attrs.get("data-value")]
            self._table[-1].append(self._cell)

    def handle_data(self, data):
        if self._cell is not None:
            self._cell[0] += data

    def handle_endtag(self, tag):
        if tag == "td":
            self._cell = None
        elif tag == "table":
            self._table = None


def tables_of(html: str) -> dict:
    parser = Tables()
    parser.feed(html)
    return {name: [row for row in rows if row] for name, rows in parser.tables.items()}


@pytest.fixture(scope="module")
def coverage_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "cov"
    assert main(["coverage", "--anatomy", "phantom-1", "--checkpoints", "50", "--out", str(out), *SMALL]) == 0
    return out


def test_coverage_writes_the_page_whose_table_is_coverage_json(coverage_folder):
    html = (coverage_folder / "report.html").read_text(encoding="utf-8")
    document = json.loads((coverage_folder / "coverage.json").read_text(encoding="utf-8"))
    rows = tables_of(html)["coverage-table"]
    assert len(rows) == len(document["summary"]) == 14  # 2 fibers x (whole surface + 6 regions)
    for row, expected in zip(rows, document["summary"]):
        assert [c[0] for c in row[:4]] == [expected["anatomy"], expected["region"] or "whole surface",
                                           expected["fiber"], "paper"]
        values = [float(c[1]) for c in row[5:7] + row[10:]]
        assert values == [expected[k] for k in ("area_cm2_mean", "area_cm2_std", "laser_cm2_mean",
                                                "paper_cm2_mean", "strict_cm2_mean", "scored_area_cm2")]
        assert row[5][0] == f"{expected['area_cm2_mean']:.3f}"
        estimate = expected.get("estimate")
        if estimate and estimate["asymptote_cm2"] is not None:  # the estimate beside the witnessed area
            assert float(row[8][1]) == estimate["asymptote_cm2"] >= expected["area_cm2_mean"]
        else:
            assert row[8][0] == "-"
    assert html.count(plotly_bundle()[0]) == 1 and "<script src" not in html  # plotly.js inline once, offline
    assert 'id="convergence-plot"' in html and 'id="ratio-plot"' in html and 'id="tissue-map"' in html
    assert document["versions"]["git_revision"]["commit"][:12] in html
    assert html.count("larynxShowRun(this)") == 2  # a button per run


def test_the_page_is_the_same_for_the_same_folder(coverage_folder):
    kind, html, _ = report_html(coverage_folder)
    assert kind == "coverage" and html == (coverage_folder / "report.html").read_text(encoding="utf-8")


def test_without_checkpoints_the_convergence_plot_shows_the_run_s_end_and_its_extrapolation(coverage_folder):
    from larynx_sim.analysis.report.figures import convergence_figure, extrapolated_curve

    document = json.loads((coverage_folder / "coverage.json").read_text(encoding="utf-8"))
    for run in document["runs"]:
        del run["convergence"]
    text = "".join(coverage_body(document, None, []))
    assert "convergence-plot" in text and "--checkpoints" in text
    figure = convergence_figure(document["runs"], "paper", False)
    solid = [t for t in figure.data if t.mode == "lines+markers"]
    assert [list(t.x) for t in solid] == [[r["configs"]] for r in document["runs"]]
    for run in document["runs"]:
        curve = extrapolated_curve(run)
        if curve is not None:  # from the witnessed area at N to 8 N, inside its band
            assert curve["configs"][0] == run["configs"] and curve["configs"][-1] == 8 * run["configs"]
            assert curve["area"][0] == pytest.approx(run["estimate"]["witnessed_cm2"])
            assert all(lo - 1e-9 <= a <= hi + 1e-9 for lo, a, hi in zip(curve["low"], curve["area"], curve["high"]))


def test_no_report_skips_the_page(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["coverage", "--anatomy", "phantom-1", "--fiber", "steerable", "--configs", "20", "--rays", "10",
                 "--quiet", "--no-report", "--out", str(out)]) == 0
    assert (out / "coverage.json").is_file() and not (out / "report.html").exists()
    assert "report.html" not in capsys.readouterr().out
    assert main(["report", str(out)]) == 0  # the command writes it afterwards
    assert "coverage page" in capsys.readouterr().out and (out / "report.html").is_file()


@pytest.mark.parametrize("argv, message", [
    (["report", "{tmp}"], "is not a coverage, sweep or phantom results folder"),
    (["report", "{tmp}/absent"], "does not exist"),
    (["report", "{tmp}", "--max-faces", "10"], "--max-faces 10 is not allowed"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, argv, message):
    (tmp_path / "coverage.json").write_text("[]", encoding="utf-8") if "--max-faces" in argv else None
    assert main([a.format(tmp=tmp_path) for a in argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("larynx-sim report: error:") and message in err and err.count("\n") == 1


def test_a_broken_document_is_bad_input(tmp_path, capsys):
    (tmp_path / "coverage.json").write_text('{"runs": []}', encoding="utf-8")
    assert main(["report", str(tmp_path)]) == 2
    assert "lacks what a coverage document holds" in capsys.readouterr().err


def test_the_page_inlines_its_own_plotly_build_once_not_pip_s_full_one(coverage_folder):
    from plotly.offline import get_plotlyjs

    code, traces = plotly_bundle()
    html = (coverage_folder / "report.html").read_text(encoding="utf-8")
    assert html.count(code) == 1 and get_plotlyjs()[:2000] not in html
    assert traces == {"scatter", "bar", "mesh3d"} and len(code) < 2_500_000 < len(get_plotlyjs())


def test_the_bundle_s_build_script_names_the_manifest_s_traces():
    build = ROOT / "tools" / "plotly-bundle" / "build.js"
    if not build.is_file():
        pytest.skip("tools/plotly-bundle is not in this tree")
    listed = re.search(r"const TRACES = \[([^\]]*)\]", build.read_text(encoding="utf-8")).group(1)
    assert set(re.findall(r"'(\w+)'", listed)) == plotly_bundle()[1]


def test_a_trace_the_bundle_lacks_is_refused():
    import plotly.graph_objects as go

    with pytest.raises(InternalError, match="no heatmap trace"):
        report_page.figure(go.Figure(go.Heatmap(z=[[1, 2]])), "x")


def test_an_altered_bundle_is_our_failure(tmp_path, monkeypatch):
    from importlib import resources

    assets = tmp_path / "assets"
    assets.mkdir()
    real = resources.files("larynx_sim.analysis") / "assets"
    (assets / "plotly-report.json").write_text((real / "plotly-report.json").read_text(encoding="utf-8"),
                                               encoding="utf-8")
    (assets / "plotly-report.min.js").write_bytes((real / "plotly-report.min.js").read_bytes() + b"//")
    monkeypatch.setattr(report_page.resources, "files", lambda _: tmp_path)
    plotly_bundle.cache_clear()
    try:
        with pytest.raises(InternalError, match="does not match its manifest"):
            plotly_bundle()
        (assets / "plotly-report.min.js").unlink()
        with pytest.raises(InternalError, match="cannot be read"):
            plotly_bundle()
        (assets / "plotly-report.min.js").write_bytes((real / "plotly-report.min.js").read_bytes())
        (assets / "plotly-report.json").write_text("[]", encoding="utf-8")
        with pytest.raises(InternalError, match="cannot be read"):
            plotly_bundle()
    finally:
        plotly_bundle.cache_clear()


def test_pose_arrows_are_closed_and_end_at_their_points_along_their_directions():
    import trimesh

    points = [np.array([1e-3, 2e-3, 3e-3]), np.array([0.0, -4e-3, 0.0])]
    directions = [np.array([0.0, 0.0, -2.0]), np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)]
    vertices, faces = pose_arrows(list(zip(points, directions)))
    assert faces.dtype == np.uint16 and len(faces) == 2 * 6 * 8 and len(vertices) == 2 * 26
    for index, (point, direction) in enumerate(zip(points, directions)):
        arrow = trimesh.Trimesh(vertices, faces[index * 48:(index + 1) * 48], process=False)
        arrow.remove_unreferenced_vertices()
        assert arrow.is_watertight and arrow.is_winding_consistent and arrow.volume > 0  # outward faces
        axis = direction / np.linalg.norm(direction)
        along = (arrow.vertices - point * 1e3) @ axis
        assert along.max() == pytest.approx(0.0, abs=1e-5) and along.min() == pytest.approx(-8.0, abs=1e-5)
        tip = arrow.vertices[np.argmax(along)]
        np.testing.assert_allclose(tip, point * 1e3, atol=1e-5)
    empty_vertices, empty_faces = pose_arrows([])
    assert empty_vertices.shape == (0, 3) and empty_faces.shape == (0, 3)
    assert pose_arrows([(points[0], directions[0])] * 2521)[1].dtype == np.uint32  # 65,546 vertices


def test_face_states_from_hits_and_covered():
    states = face_states(np.array([0, 3, 1, 0]), np.array([False, True, False, False]))
    assert states.tolist() == [UNREACHED, REACHED_AND_SEEN, REACHED_ONLY, UNREACHED]


def _grid(n: int):
    """A flat n x n grid of 2 n^2 triangles over 10 mm [m]."""
    x, y = np.meshgrid(np.linspace(0, 0.01, n + 1), np.linspace(0, 0.01, n + 1))
    vertices = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    a = (np.arange(n)[:, None] * (n + 1) + np.arange(n)[None, :]).ravel()
    faces = np.concatenate([np.stack([a, a + 1, a + n + 1], 1), np.stack([a + 1, a + n + 2, a + n + 1], 1)])
    return vertices, faces


def test_decimation_keeps_the_budget_the_shape_and_small_covered_patches():
    vertices, faces = _grid(100)  # 20,000 faces
    states = np.zeros((2, len(faces)), np.uint8)
    states[0, 7] = REACHED_AND_SEEN  # one covered face
    states[1, :] = REACHED_ONLY
    mesh = decimate(vertices, faces, states, max_faces=2_000)
    assert mesh.decimated and 1_000 < len(mesh.faces) <= 2_000 and mesh.original_faces == 20_000
    assert mesh.states.shape == (2, len(mesh.faces))
    assert (mesh.states[0] == REACHED_AND_SEEN).sum() >= 1 and (mesh.states[1] == REACHED_ONLY).all()
    assert np.allclose(mesh.vertices.min(0), 0.0, atol=3e-4) and np.allclose(mesh.vertices.max(0)[:2], 0.01,
                                                                             atol=3e-4)
    area = 0.5 * np.linalg.norm(np.cross(*(mesh.vertices[mesh.faces[:, k]] - mesh.vertices[mesh.faces[:, 0]]
                                           for k in (1, 2))), axis=1).sum()
    assert area == pytest.approx(1e-4, rel=0.1)  # still the 10 x 10 mm square (the rim moves in half a cell)
    assert mesh.faces.max() < len(mesh.vertices)
    same = decimate(vertices, faces, states, max_faces=20_000)
    assert not same.decimated and same.faces is not None and len(same.faces) == 20_000


@pytest.fixture(scope="module")
def sweep_folder(tmp_path_factory):
    root = tmp_path_factory.mktemp("sweep")
    study = root / "tiny.toml"
    study.write_text('[study]\nname = "tiny"\nprotocol = "paper"\nconfigs = 60\nrays = 20\nseeds = 1\n'
                     'fibers = ["steerable"]\nanatomies = ["phantom-1"]\n\n[grid]\n"sheath.n_notches" = [10, 12]\n'
                     '"sheath.notch_width_mm" = [1.0]\n', encoding="utf-8")
    out = root / "out"
    assert main(["sweep", str(study), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    return out


def test_sweep_page_links_each_design_to_its_toml(sweep_folder):
    html = (sweep_folder / "report.html").read_text(encoding="utf-8")
    document = json.loads((sweep_folder / "sweep.json").read_text(encoding="utf-8"))
    rows = tables_of(html)["sweep-table"]
    assert [r[0][0] for r in rows] == [d["label"] for d in document["designs"]]
    for row, design in zip(rows, document["designs"]):
        point = next(p for p in document["per_design"]["steerable"]["points"] if p["design"] == design["label"])
        assert float(row[4][1]) == point["mean"]  # design, feasible, 2 swept keys, then the mean
        assert float(row[2][1]) == design["swept"]["sheath.n_notches"]
    for index, design in enumerate(document["designs"]):
        toml = next((sweep_folder / "designs").glob(f"{index:02d}_*.toml"))
        assert f'href="designs/{toml.name}"' in html
        loaded = load_design(toml)
        assert loaded.to_toml_tables() == design["design"]
    assert 'href="jobs/' in html and "larynxLinkPoints" in html and 'id="pareto-plot"' in html
    assert 'id="design-0"' in html and html.count("parameter-") >= 2


def _map_buttons(html_text: str) -> dict[str, tuple[str, np.ndarray]]:
    """The tissue map's buttons: id -> (label, the states (uint8 per page face) it shows)."""
    import base64
    from html import unescape
    import re

    found = {}
    for button, data, label in re.findall(r'<button id="(map-\d+)"[^>]*data-run=\'([^\']*)\'[^>]*>([^<]*)</button>',
                                          html_text):
        states = json.loads(unescape(data))["states"]
        found[button] = (unescape(label), np.frombuffer(base64.b64decode(states), np.uint8))
    return found


def _stored_states(folder, key: str, max_faces: int) -> np.ndarray:
    """The page states of a stored job's map: face_states of its masks, decimated as the page is."""
    from larynx_sim.analysis.coverage_map import map_masks
    from larynx_sim.sim.review.page import MAX_FACES
    from larynx_sim.sim.scene.builder import SceneDescription, load_scene_anatomy

    entry = json.loads((folder / "jobs" / f"{key}.json").read_text(encoding="utf-8"))
    scored = load_scene_anatomy(SceneDescription(anatomy=entry["record"]["anatomy_source"])).scored
    states = face_states(*map_masks(entry["map"]))
    assert len(states) == entry["map"]["faces"] == len(scored.faces)
    return decimate(scored.vertices, scored.faces, states, min(max_faces, MAX_FACES)).states[0]


def test_sweep_page_shows_each_design_s_map_from_its_row_and_points(sweep_folder):
    import re

    html = (sweep_folder / "report.html").read_text(encoding="utf-8")
    document = json.loads((sweep_folder / "sweep.json").read_text(encoding="utf-8"))
    buttons = _map_buttons(html)
    row_links = re.findall(r'data-map="(map-\d+)"', html)
    assert len(buttons) == len(row_links) == len(document["designs"]) == 2  # one map per design (one anatomy)
    points = json.loads(re.search(r'larynxLinkPoints\("pareto-plot", \{[^}]*\}, (\{[^}]*\})\)', html).group(1))
    for design, button in zip(document["designs"], row_links):
        job = next(j for j in document["jobs"] if j["design"] == design["label"])
        label, states = buttons[button]
        assert label == f"{design['label']} / {job['anatomy']} / {job['fiber']}" and points[design["label"]] == button
        expected = _stored_states(sweep_folder, job["key"], 20_000)
        assert np.array_equal(states, expected) and (states == REACHED_AND_SEEN).any()
    assert not np.array_equal(buttons["map-0"][1], buttons["map-1"][1])  # each design its own map
    assert tables_of(html)["sweep-table"][0][-1] == ["map", document["designs"][0]["label"]]


def test_old_entries_without_a_map_say_no_map_and_resume_keeps_sweep_json(sweep_folder, tmp_path, capsys):
    out = tmp_path / "old"
    shutil.copytree(sweep_folder, out)
    document = json.loads((out / "sweep.json").read_text(encoding="utf-8"))
    old_key = next(j["key"] for j in document["jobs"] if j["design"] == document["designs"][1]["label"])
    for path in (out / "jobs").glob("*.json"):  # the second design's jobs as an earlier larynx-sim wrote them
        entry = json.loads(path.read_text(encoding="utf-8"))
        assert set(entry) == {"key", "job", "record", "map"} and "map" not in entry["record"]
        if entry["key"] == old_key:
            path.write_text(json.dumps({k: v for k, v in entry.items() if k != "map"}, indent=1) + "\n",
                            encoding="utf-8")
    _, html, notes = report_html(out)
    rows = tables_of(html)["sweep-table"]
    assert [r[-1][0] for r in rows] == ["map", "no map"]
    assert len(_map_buttons(html)) == 1 and any("no map for " + document["designs"][1]["label"] in n for n in notes)
    study = sweep_folder.parent / "tiny.toml"  # the same study file: sweep.json records its path
    assert main(["sweep", str(study), "--out", str(out), "--workers", "1", "--quiet", "--resume"]) == 0
    assert "2 reused" in capsys.readouterr().out  # the entry without a map is read, not run again

    def without_timings(value):
        if isinstance(value, dict):
            return {k: without_timings(v) for k, v in value.items() if not k.endswith("_s")}
        return [without_timings(v) for v in value] if isinstance(value, list) else value

    again = json.loads((out / "sweep.json").read_text(encoding="utf-8"))
    assert without_timings(again) == without_timings(document)
    assert "map" not in (out / "sweep.json").read_text(encoding="utf-8")
    assert (out / "sweep.csv").read_bytes() == (sweep_folder / "sweep.csv").read_bytes()
    assert "map" not in json.loads((out / "jobs" / f"{old_key}.json").read_text(encoding="utf-8"))


def test_phantom_page_shows_its_numbers_and_tip_poses(tmp_path):
    poses = tmp_path / "p.csv"
    poses.write_text("x_mm,y_mm,z_mm,dx,dy,dz\n0.0,4.0,-2.0,0.0,1.0,0.0\n0.0,-4.0,-2.0,0.0,-1.0,0.0\n",
                     encoding="utf-8")
    registration = tmp_path / "T.json"
    registration.write_text(json.dumps({"matrix": np.eye(4).tolist()}), encoding="utf-8")
    out = tmp_path / "ph"
    assert main(["phantom", "--anatomy", "phantom-1", "--registration", str(registration), "--tip-poses",
                 str(poses), "--rays", "50", "--out", str(out)]) == 0
    result = write_report(out)
    assert result.kind == "phantom"
    document = json.loads((out / "phantom.json").read_text(encoding="utf-8"))
    rows = tables_of(result.path.read_text(encoding="utf-8"))["phantom-table"]
    assert [float(r[1][1]) for r in rows] == ([r["area_cm2"] for r in document["regions"].values()]
                                              + [document["area_cm2"]])
    html = result.path.read_text(encoding="utf-8")
    assert '"name":"tip poses"' in html and "tip poses drawn" not in html
    # a long tracked run is thinned on the page, not in the numbers
    header, *lines = (out / "tip_poses_mesh.csv").read_text(encoding="utf-8").splitlines()
    (out / "tip_poses_mesh.csv").write_text("\n".join([header] + lines * 750) + "\n", encoding="utf-8")
    thinned = write_report(out).path.read_text(encoding="utf-8")
    assert "1000 of the 1500 tip poses drawn" in thinned
    assert len(thinned) - len(html) < 1_000_000  # about 0.8 KB an arrow


def test_videos_are_checked_for_h264_and_stills_found(tmp_path):
    import av

    for name, codec in (("h264.mp4", "libx264"), ("old.mp4", "mpeg4")):
        with av.open(str(tmp_path / name), "w") as container:
            stream = container.add_stream(codec, rate=10)
            stream.width, stream.height, stream.pix_fmt = 32, 32, "yuv420p"
            for _ in range(3):
                frame = av.VideoFrame.from_ndarray(np.zeros((32, 32, 3), np.uint8), format="rgb24")
                container.mux(stream.encode(frame))
            container.mux(stream.encode())
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "still.png").write_bytes(b"\x89PNG")
    (tmp_path / "jobs").mkdir()
    (tmp_path / "jobs" / "skip.png").write_bytes(b"\x89PNG")
    found = {path: (kind, note) for path, kind, note in find_media(tmp_path)}
    assert found["h264.mp4"] == ("video", None)
    assert found["old.mp4"][0] == "video" and "not H.264" in found["old.mp4"][1]
    assert found["sub/still.png"] == ("image", None) and "jobs/skip.png" not in found


def test_any_fiber_is_listed_and_maps_are_found_by_their_slug(coverage_folder, tmp_path):
    """An angled fiber (file slug "angled30") in a document without pictures: its rows,
    its map button; no steerable/traditional ratio without the steerable fiber."""
    folder = tmp_path / "angled"
    shutil.copytree(coverage_folder, folder)
    document = json.loads((folder / "coverage.json").read_text(encoding="utf-8"))
    del document["pictures"]
    for entry in document["runs"] + document["summary"]:
        entry["fiber"] = "angled:30" if entry["fiber"] == "steerable" else entry["fiber"]
    (folder / "coverage.json").write_text(json.dumps(document), encoding="utf-8")
    (folder / "phantom-1_steerable.ply").rename(folder / "phantom-1_angled30.ply")
    _, html, notes = report_html(folder)
    fibers = {row[2][0] for row in tables_of(html)["coverage-table"]}
    assert fibers == {"traditional", "angled:30"}
    assert [n.split(":")[0] for n in notes] == ["phantom-1"] and "38400 faces drawn as" in notes[0]  # decimated
    assert ">phantom-1 / angled:30</button>" in html and html.count("larynxShowRun(this)") == 2
    assert "ratio-plot" not in html and "needs both the steerable and the traditional fiber" in html


# The page in headless Chromium (Debian's `chromium`; .ci/run installs it): it loads with
# no console error, its 3D view draws, its table shows coverage.json's numbers, a run
# button switches the map, a header sorts, and a video of the folder plays inline.

def _browser_missing() -> str | None:
    """Why the browser checks cannot run here, or None."""
    try:
        import websockets  # noqa: F401
    except ImportError:
        return "the DevTools client needs websockets (a dependency of larynx-sim)"
    if find_chromium() is None:
        return "no Chromium: install Debian's `chromium` (.ci/run does) to check the page in a browser"
    return None


needs_chromium = pytest.mark.skipif(_browser_missing() is not None, reason=str(_browser_missing()))

TABLE_ROWS = "Array.from(document.querySelectorAll('#coverage-table tbody tr')).map(r => " \
             "Array.from(r.cells).map(c => [c.textContent, c.dataset.value]))"


@pytest.fixture(scope="module")
def browser_page(coverage_folder, tmp_path_factory):
    """The small run's page with a video beside it (H.264 from sim.render.video, as `render --out
    DIR/clip.mp4` writes it), open in headless Chromium."""
    out = tmp_path_factory.mktemp("report-browser") / "cov"
    shutil.copytree(coverage_folder, out)
    frames = [np.full((48, 64, 3), 40 * k, np.uint8) for k in range(5)]
    write_video(out / "clip.mp4", frames, fps=10, width=64, height=48)
    write_report(out)
    with HeadlessChromium(width=1200, height=900) as browser:
        load = browser.open(out / "report.html")
        yield out, browser, load


def _picture(png: bytes) -> np.ndarray:
    return cv2.cvtColor(cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)


def _drawn(rgb: np.ndarray) -> tuple[float, int]:
    """The fraction of pixels that are not background white, and the count of green
    (reached and seen) pixels."""
    not_white = (rgb.astype(int).sum(axis=2) < 720).mean()
    r, g, b = (rgb[..., k].astype(int) for k in range(3))
    return float(not_white), int(((g > r + 40) & (g > b + 40)).sum())


@needs_chromium
def test_the_page_loads_without_errors_and_the_3d_view_draws(browser_page):
    _, browser, load = browser_page
    assert load.errors == []
    rgb = _picture(browser.screenshot("#tissue-map"))
    assert rgb.shape[0] > 400 and rgb.shape[1] > 600
    tissue, green = _drawn(rgb)
    assert tissue > 0.15, f"the 3D view looks blank: {tissue:.1%} of its pixels drawn"
    assert green > 20, "no reached-and-seen tissue drawn"
    hide_legend = "Plotly.relayout('tissue-map', {showlegend: %s}).then(() => true)"
    assert browser.evaluate(hide_legend % "false")  # its entry pose's swatch is blue too
    arrow = _picture(browser.screenshot("#tissue-map"))
    assert browser.evaluate(hide_legend % "true")
    r, g, b = (arrow[..., k].astype(int) for k in range(3))
    assert ((b > r + 60) & (b > g + 60)).sum() > 150, "the entry pose's arrow is not drawn"
    assert browser.evaluate("document.querySelectorAll('#tissue-map canvas').length") >= 1
    # the 3D view at the screen's pixel ratio (1 here), not plotly's 2x for image export
    assert browser.evaluate("[window.devicePixelRatio, Array.from(document.querySelectorAll('#tissue-map canvas'))"
                            ".every(c => c.width === Math.ceil(c.clientWidth))]") == [1, True]


@needs_chromium
def test_the_table_shows_coverage_json_s_numbers(browser_page):
    out, browser, _ = browser_page
    document = json.loads((out / "coverage.json").read_text(encoding="utf-8"))
    rows = browser.evaluate(TABLE_ROWS)
    assert len(rows) == len(document["summary"])
    keys = ("area_cm2_mean", "area_cm2_std", "laser_cm2_mean", "paper_cm2_mean", "strict_cm2_mean",
            "scored_area_cm2")
    for row, expected in zip(rows, document["summary"]):
        assert row[0][0] == expected["anatomy"] and row[2][0] == expected["fiber"]
        shown = row[5:7] + row[10:]  # between them the interval and the estimate (checked offline)
        assert [float(value) for _, value in shown] == [expected[k] for k in keys]
        assert [text for text, _ in shown] == [f"{expected[k]:.3f}" for k in keys]


@needs_chromium
def test_a_run_button_switches_the_map_and_a_header_sorts(browser_page):
    _, browser, _ = browser_page
    before = _picture(browser.screenshot("#tissue-map"))
    labels = browser.evaluate("Array.from(document.querySelectorAll('#tissue-map-runs button'))"
                              ".map(b => b.textContent)")
    assert labels == ["phantom-1 / traditional", "phantom-1 / steerable"]
    browser.evaluate("document.querySelectorAll('#tissue-map-runs button')[1].click()")
    browser.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
    after = _picture(browser.screenshot("#tissue-map"))
    assert _drawn(after)[1] > _drawn(before)[1]  # the steerable fiber covers more than the traditional
    assert browser.evaluate("document.querySelector('#tissue-map-runs button.active').textContent") == labels[1]
    browser.evaluate("document.querySelectorAll('#coverage-table th')[5].click()")  # area_cm2 mean
    values = [float(row[5][1]) for row in browser.evaluate(TABLE_ROWS)]
    assert values == sorted(values) and len(set(values)) > 1
    assert browser.errors() == []


@needs_chromium
def test_a_video_in_the_folder_plays_inline(browser_page):
    _, browser, _ = browser_page
    metadata = browser.evaluate("""new Promise(done => {
        const v = document.querySelector('video[src="clip.mp4"]');
        const report = () => done([v.readyState, v.videoWidth, v.videoHeight, v.error && v.error.code]);
        if (v.readyState >= 1) { report(); } else { v.onloadedmetadata = report; v.onerror = report; }
    })""", timeout=30)
    assert metadata == [metadata[0], 64, 48, None] and metadata[0] >= 1


def test_the_bench_s_main_job_and_reference_page(tmp_path):
    from larynx_sim.sim.bench.report import main_job, reference_page

    jobs = main_job(configs=30, rays=10)
    assert [(j.description.anatomy, j.description.instrument, j.params.protocol) for j in jobs] == [
        ("phantom-1", "traditional", "paper"), ("phantom-1", "steerable", "paper"),
        ("phantom-2", "traditional", "paper"), ("phantom-2", "steerable", "paper")]
    html = reference_page(tmp_path / "reference.html").read_text(encoding="utf-8")
    assert html.count(plotly_bundle()[0]) == 1 and html.count('class="plotly-graph-div"') == 1
    assert '"type":"mesh3d"' in html and 'id="reference"' in html


def test_a_browser_that_fails_to_start_leaves_no_process(tmp_path, monkeypatch):
    """A start that never gives a DevTools port ends the browser's whole process group."""
    import stat
    import time

    from larynx_sim.models.errors import InternalError
    from larynx_sim.sim.review import browser as report_browser

    pids = tmp_path / "pids"
    fake = tmp_path / "chromium"
    fake.write_text(f"#!/bin/sh\nsleep 60 &\necho $$ $! > {pids}\nwait\n", encoding="utf-8")
    fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setattr(report_browser, "START_TIMEOUT_S", 1.0)
    with pytest.raises(InternalError, match="no DevTools port"):
        with HeadlessChromium(executable=str(fake)):
            pass
    time.sleep(0.2)
    for pid in map(int, pids.read_text(encoding="utf-8").split()):
        try:  # gone, or a zombie that only waits for init to reap it
            state = (Path("/proc") / str(pid) / "stat").read_text(encoding="utf-8").rsplit(")", 1)[1].split()[0]
        except FileNotFoundError:
            continue
        assert state == "Z", f"process {pid} of the failed browser is still running ({state})"


@needs_chromium
def test_a_row_s_map_link_shows_that_design_s_map_in_the_browser(sweep_folder):
    html = (sweep_folder / "report.html").read_text(encoding="utf-8")
    buttons = _map_buttons(html)
    with HeadlessChromium(width=1200, height=900) as browser:
        load = browser.open(sweep_folder / "report.html")
        assert load.errors == []
        browser.evaluate("document.querySelectorAll('#sweep-table a[data-map]')[1].click()")
        active = browser.evaluate("document.querySelector('#tissue-map-runs button.active').id")
        drawn = browser.evaluate("Array.from(document.getElementById('tissue-map').data[1].intensity)")
        assert active == "map-1" and browser.errors() == []
        states = buttons["map-1"][1]
        assert drawn == [int(s) for s in states[states > 0]]
        label = json.loads((sweep_folder / "sweep.json").read_text(encoding="utf-8"))["designs"][0]["label"]
        browser.evaluate("document.getElementById('pareto-plot').emit('plotly_click', "
                         f"{{points: [{{customdata: {json.dumps(label)}}}]}})")
        assert browser.evaluate("[document.querySelector('#tissue-map-runs button.active').id, location.hash]") == [
            "map-0", "#design-0"]
        assert browser.errors() == []


def test_a_sweep_whose_page_fails_keeps_its_results(tmp_path, monkeypatch, capsys):
    from larynx_sim.sim.review import page as report

    def broken_page(folder, *args, **kwargs):
        raise ValueError("plotly broke")

    monkeypatch.setattr(report, "write_report", broken_page)
    study = tmp_path / "tiny.toml"
    study.write_text('[study]\nname = "tiny"\nprotocol = "paper"\nconfigs = 60\nrays = 20\nseeds = 1\n'
                     'fibers = ["steerable"]\nanatomies = ["phantom-1"]\n\n[grid]\n"sheath.n_notches" = [10]\n',
                     encoding="utf-8")
    out = tmp_path / "out"
    assert main(["sweep", str(study), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert (out / "sweep.json").is_file() and (out / "jobs").is_dir() and not (out / "report.html").exists()
    assert err.count("\n") == 1 and "warning" in err and "report.html" in err and "plotly broke" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "tiny.toml"]  # nothing staged left
