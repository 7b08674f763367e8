"""The hostile-input sweep of issue 24, kept as a test: the 34 cases a new user's hostile
inputs and faults found, in five kinds, each with the behaviour it must have now (one
line on stderr naming the value and what is allowed, and exit code 2; or it works).

Each test here failed on the commit before issue 24 (4decb25); docs/guides/limits.md
("Bounded inputs") says which mechanism answers each kind. The default part takes under a minute;
LARYNX_SIM_SLOW_TESTS=1 adds the long ones (20,000 tip poses within their stated
estimate, the exported scene's 12,000-step contact sweep on phantom-1 and two shared
scans, and every numeric flag of every subcommand given NaN, infinity and 1e300).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
import signal
import struct
import subprocess
import sys
import time
import zlib

import numpy as np
import pytest

from larynx_sim.sim.cli.main import main
from tests.paths import ROOT, SCANS

SLOW = os.environ.get("LARYNX_SIM_SLOW_TESTS") == "1"
slow = pytest.mark.skipif(not SLOW, reason="set LARYNX_SIM_SLOW_TESTS=1 (minutes)")
IDENTITY_MM = {"matrix": [[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]]}
TINY_RUN = ("--configs", "20", "--rays", "10", "--quiet", "--no-report")


def cli(capsys, *argv) -> tuple[int, str, str]:
    """larynx-sim in this process: exit code, stdout, stderr."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def refused(result, *words: str) -> None:
    """Exit code 2 and exactly one line on stderr holding every one of `words`."""
    code, _, err = result
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, f"exit {code}, stderr:\n{err}"
    for word in words:
        assert word in lines[0], f"{word!r} not in: {lines[0]}"


def subprocess_cli(*argv, env=None, timeout=120, **kwargs) -> subprocess.CompletedProcess:
    """larynx-sim as a command, in a new process (this checkout's code, as the tests import it)."""
    environment = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p), **(env or {})}
    return subprocess.run([sys.executable, "-m", "larynx_sim.sim.cli.main", *map(str, argv)], capture_output=True,
                          text=True, env=environment, timeout=timeout, cwd=ROOT, **kwargs, encoding="utf-8")


def write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def phantom_point() -> list[float]:
    """A point [mm] inside phantom-1's bounding box, on its axis."""
    from larynx_sim.models.anatomy.loader import load_anatomy

    lo, hi = load_anatomy("phantom-1").scored.bounds
    return list(np.round((lo + hi) / 2 * 1e3, 3))


@pytest.fixture
def registration(tmp_path) -> Path:
    return write(tmp_path / "T.json", json.dumps(IDENTITY_MM))


# --- 1. inputs that could take unbounded memory or time ---------------------------------------------------------

@pytest.mark.parametrize("command", [
    ("kinematics", "--design", "{zero}"),
    ("calibrate", "{zero}", "--out", "{tmp}/cal"),
    ("phantom", "--anatomy", "phantom-1", "--registration", "{T}", "--tip-poses", "{zero}", "--out", "{tmp}/ph"),
    ("register", "--phantom-fiducials", "{zero}", "--mesh-fiducials", "{zero}"),
    ("sweep", "{zero}", "--out", "{tmp}/sw"),
    ("render", "--trajectory", "{zero}.csv", "--still", "{tmp}/x.png"),
    ("reach", "--faces", "{zero}.csv"),
    ("coverage", "--calibration", "{zero}", *TINY_RUN, "--out", "{tmp}/cov"),
    ("phantom", "--anatomy", "phantom-1", "--registration", "{zero}", "--tip-poses", "{zero}", "--out", "{tmp}/p"),
    ("build", "--anatomy", "{tmp}/scan", "--out", "{tmp}/b"),
    ("build", "--anatomy", "{tmp}/big.stl", "--entry-mm", "0,0,0", "--toward-mm", "0,0,1", "--out", "{tmp}/b"),
], ids=["design", "calibration-csv", "tip-poses", "fiducials", "study", "trajectory", "faces", "calibration-toml",
        "registration", "anatomy-toml", "mesh"])
def test_every_input_file_is_bounded_before_reading(command, tmp_path, registration, capsys):
    """/dev/zero (endless) as every kind of input file, and a mesh over its byte limit:
    refused once the limit is read, in one line (before: grew past 3 GB, no message)."""
    mesh_limit = 200_000_000  # models.files.input_files.MESH_LIMIT (test_the_limits_are_the_documented_ones)
    for suffix in (".csv", ".toml"):  # readers that pick the format by the suffix get /dev/zero by that name
        (tmp_path / f"zero{suffix}").symlink_to("/dev/zero")
    (tmp_path / "scan").mkdir()
    (tmp_path / "scan" / "anatomy.toml").symlink_to("/dev/zero")
    (tmp_path / "scan" / "tissue.stl").write_bytes(b"solid x\nendsolid x\n")
    with open(tmp_path / "big.stl", "wb") as handle:  # sparse: no disk used
        handle.truncate(mesh_limit + 1)
    argv = [a.format(zero="/dev/zero", tmp=tmp_path, T=registration) for a in command]
    argv = [str(tmp_path / Path(a).name) if a.startswith("/dev/zero.") else a for a in argv]
    refused(cli(capsys, *argv), "larger than the")


@pytest.mark.parametrize("key, value, words", [
    ("notch_spacing_mm", "1e6", ("sheath.notch_spacing_mm = 1e+06", "[0.05, 10] mm")),
    ("end_cap_length_mm", "1e9", ("sheath.end_cap_length_mm = 1e+09", "[0, 20] mm")),
])
def test_every_design_length_has_a_physical_range(key, value, words, tmp_path, capsys):
    """Before: 1e6 mm spacing reached coverage and grew past 8 GB; a 1e9 mm end cap was accepted."""
    design = write(tmp_path / "d.toml", f"[sheath]\n{key} = {value}\n")
    refused(cli(capsys, "coverage", "--design", design, "--anatomy", "phantom-1", "--fiber", "steerable",
                *TINY_RUN, "--out", tmp_path / "out"), *words)


def test_render_bounds_the_physics_it_plays(tmp_path, capsys):
    """`render --still --time-s 3600` on a 3,600 s trajectory: refused at once, naming the
    limit and its cost (before: ran past 240 s)."""
    trajectory = write(tmp_path / "hour.csv", "t_s,tendon_mm\n0,0\n3600,1\n")
    start = time.perf_counter()
    refused(cli(capsys, "render", "--trajectory", trajectory, "--still", tmp_path / "x.png", "--time-s", "3600"),
            "--time-s 3600 s is not allowed", "at most 600 s")
    assert time.perf_counter() - start < 10.0


def test_phantom_states_its_cost_before_the_work_starts(tmp_path, registration, phantom_point, capsys,
                                                        monkeypatch):
    """20,000 tip poses: the estimate is said before any ray is cast (before: ran past
    120 s without a word); more poses than MAX_POSES are refused."""
    from larynx_sim.sim.coverage import phantom_experiment

    row = ",".join(map(str, phantom_point)) + ",0,0,1\n"
    poses = write(tmp_path / "poses.csv", "x_mm,y_mm,z_mm,dx,dy,dz\n" + row * 20_000)

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(phantom_experiment, "run_phantom_experiment", interrupted)
    code, _, err = cli(capsys, "phantom", "--anatomy", "phantom-1", "--registration", registration, "--tip-poses",
                       poses, "--out", tmp_path / "ph")
    lines = err.strip().splitlines()
    assert code == 130 and len(lines) == 2, err
    assert "20000 tip poses x 1000 rays: about" in lines[0] and lines[1] == "larynx-sim phantom: interrupted"
    from larynx_sim.models.endoscope.tracked_poses import MAX_POSES

    many = write(tmp_path / "many.csv", "x_mm,y_mm,z_mm,dx,dy,dz\n" + row * (MAX_POSES + 1))
    refused(cli(capsys, "phantom", "--anatomy", "phantom-1", "--registration", registration, "--tip-poses", many,
                "--out", tmp_path / "ph"), f"{MAX_POSES + 1} tip poses are not allowed")


def test_the_limits_are_the_documented_ones():
    """docs/guides/limits.md ("One line, and an exit code") quotes these."""
    from larynx_sim.models.files import input_files

    assert (input_files.TEXT_LIMIT, input_files.MESH_LIMIT, input_files.PIXEL_LIMIT) == (8e6, 2e8, 1e8)


def test_bench_repeats_is_a_bounded_flag(capsys):
    """Before: MemoryError, exit code 1."""
    refused(cli(capsys, "bench", "--repeats", str(10**12), "--only", "settle"), "--repeats 1000000000000",
            "must be in [1, 10000]")


# --- 2. designs that cannot be built ------------------------------------------------------------------------------

@pytest.mark.parametrize("fiber, table, words", [
    ("steerable", "[sheath]\nouter_diameter_mm = 3\ninner_diameter_mm = 2.6\nnotch_width_mm = 2.5\n",
     ("outer diameter is 3.00 mm", "2.00 mm working channel")),
    ("traditional", "[traditional_fiber]\ndiameter_mm = 5\n", ("traditional fiber's diameter is 5.00 mm",)),
])
def test_an_instrument_that_does_not_pass_the_channel_is_refused(fiber, table, words, tmp_path, capsys):
    """A 3 mm sheath or a 5 mm traditional fiber for the 2 mm channel (before: coverage ran)."""
    design = write(tmp_path / "d.toml", table)
    refused(cli(capsys, "coverage", "--design", design, "--anatomy", "phantom-1", "--fiber", fiber, *TINY_RUN,
                "--out", tmp_path / "out"), *words)


@pytest.mark.parametrize("command", [("kinematics", "--compare-sim"), ("build", "--sheath-only", "--out", "{tmp}/b")])
@pytest.mark.parametrize("table, words", [
    ("density_kg_m3 = 1e-9", ("sheath.density_kg_m3 = 1e-09", "[1000, 25000]")),
    ("youngs_modulus_gpa = 1e-300", ("sheath.youngs_modulus_gpa = 1e-300", "[10, 1000] GPa")),
])
def test_every_material_constant_has_a_physical_range(command, table, words, tmp_path, capsys):
    """Before: MuJoCo's "mass and inertia ... mjMINVAL" and a SettleError, exit code 1."""
    design = write(tmp_path / "d.toml", f"[sheath]\n{table}\n")
    refused(cli(capsys, *[a.format(tmp=tmp_path) for a in command], "--design", design), *words)


# --- 3. study folders never lose or mix finished work -------------------------------------------------------------

STUDY = """[study]
name = "{name}"
protocol = "paper"
configs = 60
rays = 10
seeds = 1
fibers = ["steerable"]
anatomies = ["phantom-1"]
[[design]]
label = "{name}-design"
[design.sheath]
n_notches = {notches}
notch_width_mm = 1.0
"""


@pytest.fixture
def two_studies(tmp_path):
    a = write(tmp_path / "a.toml", STUDY.format(name="study-a", notches=10))
    b = write(tmp_path / "b.toml", STUDY.format(name="study-b", notches=12))
    return a, b


def _names(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir()} if folder.exists() else set()


def test_resume_with_another_study_is_refused_naming_both(two_studies, tmp_path, capsys):
    """Before: B ran from scratch and deleted A's finished jobs and sweep.json without a word."""
    a, b = two_studies
    out = tmp_path / "out"
    assert cli(capsys, "sweep", a, "--out", out, "--workers", "1", "--quiet", "--no-report")[0] == 0
    before = {p.name: p.read_bytes() for p in (out / "jobs").iterdir()}
    refused(cli(capsys, "sweep", b, "--out", out, "--workers", "1", "--resume"), "'study-a'", "'study-b'",
            "--force")
    refused(cli(capsys, "sweep", b, "--out", out, "--workers", "1"), "'study-a'", "'study-b'")
    assert {p.name: p.read_bytes() for p in (out / "jobs").iterdir()} == before and (out / "sweep.json").is_file()
    code, _, err = cli(capsys, "sweep", b, "--out", out, "--workers", "1", "--quiet", "--no-report", "--force")
    assert code == 0, err
    assert json.loads((out / "sweep.json").read_text(encoding="utf-8"))["study"]["name"] == "study-b"
    assert not set(before) & _names(out / "jobs")


def test_ctrl_c_of_a_forced_sweep_over_an_older_run_leaves_no_mixed_folder(two_studies, tmp_path, capsys,
                                                                            monkeypatch):
    """Before: A's sweep.json beside a jobs/ folder holding jobs of both A and B."""
    from larynx_sim.sim.studies import sweep

    a, b = two_studies
    out = tmp_path / "out"
    assert cli(capsys, "sweep", a, "--out", out, "--workers", "1", "--quiet", "--no-report")[0] == 0

    def interrupted(job):
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep, "run_mapped_job", interrupted)
    code, _, _ = cli(capsys, "sweep", b, "--out", out, "--workers", "1", "--quiet", "--force")
    assert code == 130
    assert "sweep.json" not in _names(out) and not _names(out / "jobs")
    assert json.loads((out / "study.json").read_text(encoding="utf-8"))["name"] == "study-b"


def test_a_second_sweep_into_the_same_folder_is_refused(two_studies, tmp_path, capsys):
    """Before: two sweeps into one folder at once were not guarded."""
    from larynx_sim.sim.studies.sweep_folder import sweep_lock

    a, _ = two_studies
    out = tmp_path / "out"
    with sweep_lock(out):  # as a sweep running in another process holds it
        refused(cli(capsys, "sweep", a, "--out", out, "--workers", "1"), "is in use by another sweep", "pid")
    assert not out.exists()


def test_an_interrupted_sweep_into_a_new_folder_leaves_nothing_behind(two_studies, tmp_path, capsys,
                                                                     monkeypatch):
    """Ctrl-C before the first job of a sweep into a new folder, and `--resume` into a new
    folder, leave no folder (before: an empty output folder was left behind)."""
    from larynx_sim.sim.studies import sweep

    a, _ = two_studies

    def interrupted(job):
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep, "run_mapped_job", interrupted)
    assert cli(capsys, "sweep", a, "--out", tmp_path / "new", "--workers", "1", "--quiet")[0] == 130
    assert not (tmp_path / "new").exists()
    refused(cli(capsys, "sweep", a, "--out", tmp_path / "new2", "--workers", "1", "--resume"), "--resume")
    assert not (tmp_path / "new2").exists()


# --- 4. one line, and the right exit code -------------------------------------------------------------------------

def _fiducials(path: Path, scale: float) -> Path:
    rows = [[0, 0, 0], [10, 0, 0], [0, 10, 0], [0, 0, 10]]
    return write(path, "x_mm,y_mm,z_mm\n" + "".join(",".join(f"{v * scale:g}" for v in r) + "\n" for r in rows))


def test_register_with_1e300_mm_fiducials_is_refused(tmp_path, capsys):
    """Before: `LinAlgError: SVD did not converge` as an internal error."""
    refused(cli(capsys, "register", "--phantom-fiducials", _fiducials(tmp_path / "a.csv", 1e299),
                "--mesh-fiducials", _fiducials(tmp_path / "b.csv", 1.0)), "x_mm = 1e+300", "+-10000 mm")


def _png_bomb(path: Path, side: int) -> Path:
    """A PNG whose header says side x side RGB pixels, with a few KB of data."""
    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))

    header = struct.pack(">IIBBBBB", side, side, 8, 2, 0, 0, 0)
    data = zlib.compress(b"\0" * 100_000, 9)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", data) + chunk(b"IEND", b""))
    return path


def test_measure_angle_refuses_a_decompression_bomb_and_a_folder(tmp_path, capsys):
    """Before: an OpenCV assertion (exit 1), and "does not exist" for a folder."""
    refused(cli(capsys, "measure-angle", _png_bomb(tmp_path / "bomb.png", 60_000)), "60000 x 60000 px",
            "at most 100 megapixels")
    refused(cli(capsys, "measure-angle", tmp_path), "is a folder")
    tiny = _png_bomb(tmp_path / "tiny.png", 8)  # more image data than its header holds
    result = subprocess_cli("measure-angle", tiny)  # libpng's C-level warning went to stderr (found by the flag sweep)
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1, result.stderr


@pytest.fixture
def without_charset_normalizer(monkeypatch):
    """As a fresh `pip install` has it here: trimesh's optional encoding guesser absent."""
    monkeypatch.setitem(sys.modules, "charset_normalizer", None)


def _binary_stl(path: Path, triangles: int, promised: int) -> Path:
    rng = np.random.default_rng(0)
    body = b"".join(rng.random(12).astype("<f4").tobytes() + b"\0\0" for _ in range(triangles))
    path.write_bytes(b"\0" * 80 + struct.pack("<I", promised) + body)
    return path


def test_a_garbage_ascii_stl_is_the_files_fault_not_a_missing_module(tmp_path, capsys, without_charset_normalizer):
    """`reach --faces` on a garbage ASCII STL (before: "could not be read ...: No module named ...")."""
    garbage = tmp_path / "g.stl"
    garbage.write_bytes(b"solid x\nfacet \xff\xfe normal\n\x80 garbage\nendsolid\n")
    refused(cli(capsys, "reach", "--faces", garbage, "--configs", "50", "--quiet"), "g.stl' line 2",
            "is not ASCII")


@pytest.mark.parametrize("promised", [1, 0])
def test_a_binary_stl_whose_count_is_too_small_is_the_files_fault(promised, tmp_path, capsys, registration,
                                                                  without_charset_normalizer):
    """`phantom` on a binary STL whose triangle count is too small or zero (before: "No module named ...")."""
    mesh = _binary_stl(tmp_path / "m.stl", 5, promised)
    poses = write(tmp_path / "p.csv", "x_mm,y_mm,z_mm,dx,dy,dz\n0,0,0,0,0,1\n")
    refused(cli(capsys, "phantom", "--anatomy", mesh, "--entry-mm", "0,0,0", "--toward-mm", "0,0,1",
                "--registration", registration, "--tip-poses", poses, "--out", tmp_path / "ph"),
            f"header promises {promised} triangles", "5 triangles' worth")


def test_a_mesh_with_1e30_coordinates_is_one_line(tmp_path, capsys):
    """Before: 3-5 lines (numpy and trimesh warnings around the message)."""
    from larynx_sim.models.anatomy.phantom import build_phantom

    phantom = build_phantom("phantom-1").tissue
    corners = phantom.vertices[phantom.faces].astype("<f4") * 1e33  # [m] -> 1e30 mm
    body = b"".join(np.zeros(3, "<f4").tobytes() + c.tobytes() + b"\0\0" for c in corners)
    mesh = tmp_path / "huge.stl"
    mesh.write_bytes(b"\0" * 80 + struct.pack("<I", len(corners)) + body)
    refused(cli(capsys, "coverage", "--anatomy", mesh, "--entry-mm", "0,0,0", "--toward-mm", "0,0,1", *TINY_RUN,
                "--out", tmp_path / "out"), "huge.stl' spans", "a larynx spans 20-300 mm")


def test_tip_poses_with_1e300_directions_work_without_a_warning(tmp_path, capsys, registration, phantom_point):
    """Before: numpy overflow warnings around the output; the directions are normalised exactly."""
    x, y, z = phantom_point
    poses = write(tmp_path / "p.csv", f"x_mm,y_mm,z_mm,dx,dy,dz\n{x},{y},{z},0,0,1e300\n{x},{y},{z},1e300,1e300,0\n")
    code, out, err = cli(capsys, "phantom", "--anatomy", "phantom-1", "--registration", registration,
                         "--tip-poses", poses, "--rays", "50", "--out", tmp_path / "ph")
    assert code == 0 and err == "", err
    mapped = (tmp_path / "ph" / "tip_poses_mesh.csv").read_text(encoding="utf-8").splitlines()[1:]
    directions = np.array([[float(v) for v in line.split(",")[3:6]] for line in mapped])
    np.testing.assert_allclose(directions, [[0, 0, 1], [math.sqrt(0.5), math.sqrt(0.5), 0]], atol=1e-15)


def test_glfw_without_a_display_is_one_line(tmp_path):
    """MUJOCO_GL=glfw, no DISPLAY: before, GLFW's warnings around an internal error."""
    env = {"MUJOCO_GL": "glfw", "DISPLAY": "", "WAYLAND_DISPLAY": ""}
    result = subprocess_cli("render", "--still", str(tmp_path / "never-written.png"), env=env)
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2 and len(lines) == 1, result.stderr
    assert "MUJOCO_GL=glfw needs a display" in lines[0]


def test_divergence_beyond_the_fibers_na_is_refused_like_the_design_files(tmp_path, capsys):
    """Before: --divergence-deg 90 accepted (exit 0), the design file's 90 refused."""
    refused(cli(capsys, "coverage", "--divergence-deg", "90", "--anatomy", "phantom-1", "--fiber", "steerable",
                *TINY_RUN, "--out", tmp_path / "out"), "--divergence-deg 90", "2 asin(NA) = 60 deg")
    design = write(tmp_path / "d.toml", "[fiber]\nbeam_divergence_deg = 90\n")
    refused(cli(capsys, "coverage", "--design", design, "--anatomy", "phantom-1", "--fiber", "steerable",
                *TINY_RUN, "--out", tmp_path / "out"), "beam_divergence_deg = 90")


def test_a_hull_cache_entry_replaced_by_a_folder_is_healed(tmp_path, monkeypatch, capsys):
    """Before: the next hull computation failed as an "output ... is a folder" (exit 2)."""
    from larynx_sim.models.collision import convex_decomposition as cd

    monkeypatch.setenv("LARYNX_SIM_CACHE", str(tmp_path / "cache"))
    cheap = cd.DecompositionParams(threshold=0.5, resolution=200, mcts_nodes=1, mcts_iterations=5,
                                   mcts_max_depth=1, max_convex_hull=4)
    wall = _box_wall()
    first = cd.decompose(wall, cheap)
    entry = tmp_path / "cache" / "coacd" / f"{first.key}.npz"
    entry.unlink()
    entry.mkdir()
    (entry / "inside").write_text("not ours", encoding="utf-8")
    again = cd.decompose(wall, cheap)
    assert not again.from_cache and len(again.hulls) == len(first.hulls) and entry.is_file()
    assert "is not a file: removed, computing it again" in capsys.readouterr().err


def _box_wall():
    """A closed 30 mm box [m]: a wall CoACD cuts in a moment."""
    from larynx_sim.models.anatomy.surfaces import TriangleMesh

    v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float) * 30e-3
    f = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4], [2, 6, 3], [3, 6, 7],
                  [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]])
    return TriangleMesh(vertices=v, faces=f)


def test_writing_to_a_closed_stdout_is_one_line_and_not_zero():
    """`larynx-sim kinematics --json >&-`: before, exit code 0 and the output lost."""
    result = _closed_stdout("kinematics", "--json")
    lines = result.stderr.strip().splitlines()
    assert result.returncode != 0 and len(lines) == 1 and "standard output is closed" in lines[0], result.stderr


def _closed_stdout(*argv) -> subprocess.CompletedProcess:
    environment = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    command = " ".join([sys.executable, "-m", "larynx_sim.sim.cli.main", *argv]) + " >&-"
    return subprocess.run(["bash", "-c", command], stderr=subprocess.PIPE, text=True, env=environment, timeout=120,
                          cwd=ROOT, encoding="utf-8")


def test_a_calibration_slope_of_1e300_deg_per_mm_is_refused(tmp_path):
    """Before: accepted."""
    from larynx_sim.models.errors import ParameterError
    from larynx_sim.models.sheath.calibration import load_calibration

    path = write(tmp_path / "c.toml", "[calibration]\nslope_deg_per_mm = 1e300\nintercept_deg = 0\n")
    with pytest.raises(ParameterError, match=r"slope_deg_per_mm = 1e\+300 is not allowed: must be in \(0, 1000\]"):
        load_calibration(path)


def test_a_registration_that_shifts_by_1e300_mm_is_refused(tmp_path, capsys, phantom_point):
    """Before: accepted, with numpy overflow warnings."""
    matrix = [row[:] for row in IDENTITY_MM["matrix"]]
    matrix[0][3] = 1e300
    path = write(tmp_path / "T.json", json.dumps({"matrix": matrix}))
    poses = write(tmp_path / "p.csv", "x_mm,y_mm,z_mm,dx,dy,dz\n" + ",".join(map(str, phantom_point)) + ",0,0,1\n")
    refused(cli(capsys, "phantom", "--anatomy", "phantom-1", "--registration", path, "--tip-poses", poses,
                "--out", tmp_path / "ph"), "shifts by 1e+300 mm", "at most 100000 mm")


def _children(pid: int) -> list[int]:
    found = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            found += [int(c) for c in (task / "children").read_text(encoding="utf-8").split()]
        except OSError:
            pass
    return found


def _ctrl_c_as_in_a_terminal() -> None:
    """In the command's process before it starts: SIGINT's default action and unblocked.
    A suite started in the background by a shell without job control inherits SIGINT
    ignored, and so would the command (a command started that way ignores Ctrl-C, as
    POSIX wants)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def _coacd_children(pid: int) -> list[int]:
    """The children of `pid` that run CoACD (models.collision.convex_decomposition's child)."""
    found = []
    for child in _children(pid):
        try:
            if b"_child_main" in Path(f"/proc/{child}/cmdline").read_bytes():
                found.append(child)
        except OSError:
            pass
    return found


def test_ctrl_c_during_the_hull_computation_ends_within_a_second(tmp_path):
    """`build` on a scan whose hulls are not cached, Ctrl-C while CoACD runs: ends within
    about a second and leaves no cache entry (before: 52 s, CoACD did not see the signal)."""
    from larynx_sim.models.anatomy.phantom import build_phantom

    tissue = build_phantom("phantom-1").tissue  # as a bare mesh: its wall is built and cut anew
    body = b"".join(np.zeros(3, "<f4").tobytes() + (c * 1e3).astype("<f4").tobytes() + b"\0\0"
                    for c in tissue.vertices[tissue.faces])
    mesh = tmp_path / "scan.stl"
    mesh.write_bytes(b"\0" * 80 + struct.pack("<I", len(tissue.faces)) + body)
    cache = tmp_path / "cache"
    environment = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p),
                   "LARYNX_SIM_CACHE": str(cache)}
    lo, hi = tissue.bounds
    entry = ",".join(f"{v:g}" for v in (lo + hi) / 2 * 1e3)
    toward = ",".join(f"{v:g}" for v in ((lo + hi) / 2 - [0, 0, 0.01]) * 1e3)
    errors = open(tmp_path / "stderr.txt", "wb")  # a file, not a pipe nobody reads while the command runs
    process = subprocess.Popen([sys.executable, "-m", "larynx_sim.sim.cli.main", "build", "--anatomy", mesh,
                                "--entry-mm", entry, "--toward-mm", toward, "--out", tmp_path / "b"],
                               stderr=errors, stdout=subprocess.DEVNULL, env=environment, cwd=ROOT,
                               preexec_fn=_ctrl_c_as_in_a_terminal)
    try:
        deadline = time.monotonic() + 60
        while not _coacd_children(process.pid) and time.monotonic() < deadline and process.poll() is None:
            time.sleep(0.05)  # until CoACD's process runs (before issue 24: none, and the wait is the deadline)
        time.sleep(1.0)
        process.send_signal(signal.SIGINT)
        sent = time.monotonic()
        code = process.wait(timeout=30)
        took = time.monotonic() - sent
    finally:
        process.kill()
        errors.close()
    print(f"Ctrl-C during CoACD: ended {took:.2f} s after the signal")
    assert code == 130 and took < 2.0, (code, took, (tmp_path / "stderr.txt").read_text(encoding="utf-8"))
    assert not list((cache / "coacd").glob("*")) if (cache / "coacd").exists() else True


def test_render_at_16384_x_16384_is_bounded_and_says_its_limit(tmp_path, capsys):
    """Before: "offscreen rendering is unavailable" although GL works."""
    refused(cli(capsys, "render", "--still", tmp_path / "x.png", "--width", "16384", "--height", "16384"),
            "268.4 megapixels", "at most 16.8")


def test_coverage_batch_checks_its_workers_like_the_cli():
    """`CoverageBatch.run(jobs, workers=0)`: before, accepted from Python."""
    from larynx_sim.models.errors import ParameterError
    from larynx_sim.sim.coverage import CoverageBatch, CoverageJob, CoverageParams, SceneDescription

    jobs = [CoverageJob(SceneDescription("phantom-1", "steerable"), CoverageParams(configs=20, rays=10))]
    with pytest.raises(ParameterError, match=r"workers = 0 is not allowed: must be an integer in \[1, \d+\]"):
        CoverageBatch.run(jobs, workers=0)


# --- 5. the exported scene is wall-tight --------------------------------------------------------------------------

def test_the_exported_scene_holds_the_margin_and_noslip(phantom_scenes, tmp_path):
    """scene.xml as `build` writes it: the instrument's 0.4 mm contact margin and noslip
    (before: only the controller's private copy had them)."""
    import mujoco

    from larynx_sim.models.mjcf_defaults import CONTACT_MARGIN, NOSLIP_ITERATIONS
    from larynx_sim.sim.scene.files import write_scene

    model = mujoco.MjModel.from_xml_path(str(write_scene(phantom_scenes["steerable"].spec, tmp_path / "scene")))
    instrument = [i for i in range(model.ngeom) if model.geom(i).name.startswith("instrument/")
                  and model.geom_contype[i]]
    assert instrument and np.all(model.geom_margin[instrument] == CONTACT_MARGIN)
    assert model.opt.noslip_iterations == NOSLIP_ITERATIONS


@pytest.mark.parametrize("protocol", ["paper", "strict"])
def test_protocol_areas_do_not_see_the_margin(protocol, monkeypatch):
    """Same seed, same areas whether the scene's instrument has its 0.4 mm margin or none:
    the protocols count only contacts at dist <= 0 (phantom-1, steerable, 1,500 x 100)."""
    from larynx_sim.sim.coverage import run as coverage_run
    from larynx_sim.sim.coverage.run import CoverageJob, CoverageParams, run_coverage
    from larynx_sim.sim.scene.builder import SceneDescription

    job = CoverageJob(SceneDescription("phantom-1", "steerable"),
                      CoverageParams(protocol=protocol, configs=1500, rays=100, seed=3))
    with_margin = run_coverage(job)
    real_build = coverage_run.build

    def without_margin(description):
        built = real_build(description)
        assert built.model.geom_margin.max() > 0.0  # the scene has the margin (issue 24)
        built.model.geom_margin[:] = 0.0
        return built

    monkeypatch.setattr(coverage_run, "build", without_margin)
    bare = run_coverage(job)
    np.testing.assert_array_equal(with_margin.q, bare.q)
    for name, mask in with_margin.masks.items():
        np.testing.assert_array_equal(mask, bare.masks[name], err_msg=name)


def test_the_exported_scene_keeps_the_tip_out_of_the_wall(phantom_scenes):
    """100 random targets x 20 steps from zero advance on phantom-1's exported scene.xml."""
    from larynx_sim.sim.bench.suite import exported_model, physics_contact_sweep

    built = phantom_scenes["steerable"]
    start = np.array(built.start_configuration, dtype=float)
    start[5] = 0.0
    sweep = physics_contact_sweep(built, targets=100, hold_steps=20, start=start, model=exported_model(built))
    assert sweep.nans == 0 and sweep.warnings == 0 and sweep.touching >= 100
    assert sweep.deepest <= 0.2e-3 and sweep.over_0_2mm == 0


# --- the slow part ------------------------------------------------------------------------------------------------

@slow
@pytest.mark.parametrize("anatomy", ["phantom-1", "larynx2_c2", "TCGA-BA-4077"])
def test_the_exported_scene_sweep_of_12000_steps_stays_within_0_2_mm(anatomy):
    """The issue's sweep (random tendon and roll targets, 12,000 steps) on the exported
    scene.xml (before, on phantom-1: 181 steps deeper than 0.2 mm, deepest 0.98 mm)."""
    from larynx_sim.sim.bench.suite import EXPORTED_TARGETS, exported_model, physics_contact_sweep
    from larynx_sim.sim.scene.builder import SceneDescription, build

    where = anatomy if anatomy.startswith("phantom") else SCANS / anatomy
    if not Path(where).exists() and not anatomy.startswith("phantom"):
        pytest.skip(f"{where} is not here")
    built = build(SceneDescription(anatomy=str(where), instrument="steerable"))
    sweep = physics_contact_sweep(built, EXPORTED_TARGETS, model=exported_model(built))
    assert sweep.steps == 12_000 and sweep.nans == 0
    assert sweep.deepest <= 0.2e-3, f"{anatomy}: {sweep}"


@slow
def test_20000_tip_poses_finish_within_their_stated_estimate(tmp_path, registration, phantom_point):
    row = ",".join(map(str, phantom_point)) + ",0,0,1\n"
    poses = write(tmp_path / "poses.csv", "x_mm,y_mm,z_mm,dx,dy,dz\n" + row * 20_000)
    start = time.perf_counter()
    result = subprocess_cli("phantom", "--anatomy", "phantom-1", "--registration", registration, "--tip-poses",
                            poses, "--out", tmp_path / "ph", timeout=600)
    took = time.perf_counter() - start
    assert result.returncode == 0, result.stderr
    stated = float(result.stderr.split("about ")[1].split(" s")[0])
    print(f"20,000 tip poses x 1,000 rays: {took:.1f} s, stated about {stated:g} s")
    assert took <= 1.5 * stated + 15.0, (took, stated)


def _numeric_flags():
    """(command, flag, type) of every int or float option of every subcommand."""
    import argparse

    from larynx_sim.sim.cli.main import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, command in sub.choices.items():
        for action in command._actions:
            if action.type in (int, float) and action.option_strings:
                yield name, action.option_strings[0], action.type


def _required(command: str, tmp_path: Path) -> list[str]:
    """The least a command needs beside the flag under test (valid files in tmp_path)."""
    study = write(tmp_path / "s.toml", STUDY.format(name="flags", notches=10))
    poses = write(tmp_path / "p.csv", "x_mm,y_mm,z_mm,dx,dy,dz\n0,0,0,0,0,1\n")
    registration = write(tmp_path / "T.json", json.dumps(IDENTITY_MM))
    return {
        "build": ["--out", tmp_path / "b"], "sweep": [study, "--out", tmp_path / "sw"], "optimize": [study],
        "phantom": ["--anatomy", "phantom-1", "--registration", registration, "--tip-poses", poses],
        "register": ["--phantom-fiducials", _fiducials(tmp_path / "a.csv", 1.0), "--mesh-fiducials",
                     _fiducials(tmp_path / "b.csv", 1.0)],
        "calibrate": [write(tmp_path / "m.csv", "trial,dl_mm,phi_deg\n1,0,0\n1,1,50\n")],
        "measure-angle": [_photo(tmp_path / "i.png")], "report": [tmp_path],
        "render": ["--still", tmp_path / "x.png"], "reach": ["--region", "ventricles"],
    }.get(command, [])


def _photo(path: Path) -> Path:
    """A 64 x 64 PNG: a bright bar on black."""
    from PIL import Image

    pixels = np.zeros((64, 64, 3), np.uint8)
    pixels[:, 28:36] = 255
    Image.fromarray(pixels).save(path)
    return path


@slow
@pytest.mark.parametrize("command, flag, kind", list(_numeric_flags()), ids=lambda v: str(getattr(v, "__name__", v)))
def test_every_numeric_flag_refuses_nan_infinity_and_1e300(command, flag, kind, tmp_path):
    """The flags sweep: NaN, +-infinity and 1e300 (10**300 for integers) are refused with
    one line and exit code 2 (or, where a flag means any value, work), never an internal
    error, a traceback or a run without end."""
    values = ["nan", "inf", "-inf", "1e300"] if kind is float else [str(10**300), str(-10**300)]
    for value in values:
        result = subprocess_cli(command, *_required(command, tmp_path), f"{flag}={value}", timeout=120)
        lines = result.stderr.strip().splitlines()
        assert result.returncode in (0, 2) and len(lines) <= 1, (command, flag, value, result.stderr)
