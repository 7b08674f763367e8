"""`larynx-sim render`: videos and stills of a short trajectory on phantom-1, sheath-alone
stills, the coverage overlay, and bad input (one line, exit code 2, nothing written)."""

import contextlib
import io

import cv2
import numpy as np
import pytest

from larynx_sim.analysis.coverage_map import read_coverage_ply, write_coverage_ply
from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.models.errors import InputFileError
from larynx_sim.sim.cli.main import main
from larynx_sim.sim.physics.trajectory import frame_times, load_trajectory
from larynx_sim.sim.render.scene_renderer import RenderError, SceneRenderer

W, H, FPS = 160, 120, 10
# 1 s in the bending plane the external camera looks across: the fiber advances 4 mm and
# the sheath bends (tendon 0.8 mm, within the controller's rate limits).
SHORT_CSV = "t_s,tendon_mm,fiber_advance_mm\n0,0,-13\n1,1.5,-9.8\n"  # from the start: 3 mm more out, bent
SIZE = ["--width", str(W), "--height", str(H)]


@pytest.fixture(scope="module")
def gl(phantom_scenes):
    """Skips the test where offscreen GL is unavailable; also warms the hull cache."""
    try:
        SceneRenderer(phantom_scenes["steerable"], 16, 16, beam=False).close()
    except RenderError as exc:
        pytest.skip(f"offscreen rendering unavailable: {exc}")
    return phantom_scenes


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    path = tmp_path_factory.mktemp("trajectory") / "short.csv"
    path.write_text(SHORT_CSV, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def video(gl, short, tmp_path_factory):
    """(path, stdout) of the external camera's video of `short`."""
    path = tmp_path_factory.mktemp("video") / "short.mp4"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["render", "--trajectory", str(short), "--camera", "external", "--out", str(path),
                     "--fps", str(FPS), "--quiet", *SIZE])
    assert code == 0
    return path, out.getvalue()


def _read_video(path):
    capture = cv2.VideoCapture(str(path))
    frames = []
    try:
        while True:
            ok, frame = capture.read()
            if not ok:
                break
            frames.append(frame[:, :, ::-1])
    finally:
        capture.release()
    return frames


def _read_png(path):
    return cv2.imread(str(path), cv2.IMREAD_COLOR)[:, :, ::-1]


def _difference(a, b):
    return float(np.abs(a.astype(float) - b.astype(float)).mean())


def _green_pixels(image):
    r, g, b = (image[..., i].astype(int) for i in range(3))
    return int(((g > r + 40) & (g > b + 40)).sum())


def test_video_has_every_frame_moving_and_not_blank(video, short):
    path, stdout = video
    frames = _read_video(path)
    assert len(frames) == len(frame_times(load_trajectory(short), FPS)) == 11
    assert all(f.shape == (H, W, 3) for f in frames)
    assert min(float(f.std()) for f in frames) > 10.0  # measured about 38
    assert _difference(frames[0], frames[-1]) > 0.5  # measured 0.78 (a still scene: ~0): the sheath bends and advances
    assert stdout.count("\n") == 1 and str(path) in stdout
    assert "11 frames" in stdout and f"{W}x{H}" in stdout and "10 fps" in stdout
    assert not [p for p in path.parent.iterdir() if p != path]  # no temporary file left


def test_still_at_the_end_is_the_last_video_frame(video, short, tmp_path, capsys, monkeypatch):
    path = tmp_path / "end.png"
    monkeypatch.setattr("sys.stderr.isatty", lambda: True)  # a terminal: the progress bar shows
    assert main(["render", "--trajectory", str(short), "--camera", "external", "--still", str(path),
                 *SIZE]) == 0
    captured = capsys.readouterr()
    assert captured.out.count("\n") == 1 and "t = 1.000 s" in captured.out
    assert "physics" in captured.err and "1000/1000" in captured.err
    still, frames = _read_png(path), _read_video(video[0])
    assert still.shape == (H, W, 3) and still.std() > 10.0
    # Same physics at the same instant: where the picture moves (the codec shifts the rest
    # by a few levels), far closer to the last frame than to the first (measured 7 vs 64).
    first, last, still = (np.asarray(a, dtype=float) for a in (frames[0], frames[-1], still))
    moved = np.abs(first - last).sum(axis=2) > 60.0
    assert moved.sum() > 100
    assert np.abs(still - last)[moved].mean() < 0.3 * np.abs(still - first)[moved].mean()


def test_sheath_only_still_prints_its_scale(gl, tmp_path, capsys):
    path = tmp_path / "sheath.png"
    assert main(["render", "--sheath-only", "--dl-mm", "0.8", "--still", str(path),
                 "--width", "200", "--height", "240"]) == 0
    stdout = capsys.readouterr().out
    assert _read_png(path).shape == (240, 200, 3)
    assert "mm per pixel" in stdout and "simulated bend" in stdout
    mm_per_px = float(stdout.split(" mm per pixel")[0].split()[-1])
    assert 0.01 < mm_per_px < 0.2


def test_coverage_folder_is_drawn_green(gl, short, tmp_path, capsys):
    scored = gl["steerable"].anatomy.scored
    folder = tmp_path / "coverage"
    covered = np.ones(len(scored.faces), dtype=bool)
    write_coverage_ply(folder / "phantom-1_steerable.ply", scored, covered.astype(int), covered)
    images = {}
    for name, extra in (("plain", []), ("green", ["--coverage", str(folder)])):
        path = tmp_path / f"{name}.png"
        assert main(["render", "--trajectory", str(short), "--time-s", "0", "--still", str(path), "--no-beam",
                     "--quiet", *SIZE, *extra]) == 0
        images[name] = _read_png(path)
    assert _green_pixels(images["plain"]) < 20 and _green_pixels(images["green"]) > 2000


def test_angled_fiber_renders_its_beam_and_its_coverage_map(gl, short, tmp_path, capsys):
    """--fiber angled:30 builds the traditional fiber's scene, finds the coverage
    command's phantom-1_angled30.ply in a folder and draws its beam."""
    scored = gl["traditional"].anatomy.scored
    folder = tmp_path / "coverage"
    covered = np.ones(len(scored.faces), dtype=bool)
    write_coverage_ply(folder / "phantom-1_angled30.ply", scored, covered.astype(int), covered)
    path = tmp_path / "angled.png"
    assert main(["render", "--fiber", "angled:30", "--trajectory", str(short), "--camera", "external",
                 "--still", str(path), "--coverage", str(folder), "--quiet", *SIZE]) == 0
    assert "angled:30, external camera" in capsys.readouterr().out
    image = _read_png(path).astype(int)
    assert _green_pixels(image) > 2000
    assert int((image[..., 2] - image[..., 0] > 90).sum()) > 20  # the blue beam cone


def test_ply_reader_reads_what_the_coverage_command_writes(tmp_path):
    mesh = TriangleMesh(vertices=np.eye(3) * 1e-3, faces=np.array([[0, 1, 2]] * 5))
    covered = np.array([True, False, True, True, False])
    write_coverage_ply(tmp_path / "map.ply", mesh, np.arange(5), covered)
    np.testing.assert_array_equal(read_coverage_ply(tmp_path / "map.ply"), covered)
    (tmp_path / "ascii.ply").write_text("ply\nformat ascii 1.0\nelement face 2\nproperty uchar covered\n"
                                        "end_header\n1\n0\n", encoding="utf-8")
    np.testing.assert_array_equal(read_coverage_ply(tmp_path / "ascii.ply"), [True, False])  # plyfile reads ascii
    (tmp_path / "junk.ply").write_text("solid stl\n", encoding="utf-8")
    with pytest.raises(InputFileError, match="not a readable triangle PLY"):
        read_coverage_ply(tmp_path / "junk.ply")
    with pytest.raises(InputFileError, match="does not exist"):
        read_coverage_ply(tmp_path / "missing.ply")


def _refused(capsys, argv, folder):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error:" in err and "Traceback" not in err
    assert not [p for p in folder.iterdir() if p.suffix in (".mp4", ".png", ".tmp")]
    return err


def test_coverage_map_of_another_mesh_is_refused(phantom_scenes, tmp_path, capsys):
    mesh = TriangleMesh(vertices=np.eye(3) * 1e-3, faces=np.array([[0, 1, 2]] * 5))
    write_coverage_ply(tmp_path / "other.ply", mesh, np.zeros(5, int), np.zeros(5, bool))
    err = _refused(capsys, ["render", "--coverage", str(tmp_path / "other.ply"), "--still",
                            str(tmp_path / "x.png")], tmp_path)
    assert "5 faces" in err and str(len(phantom_scenes["steerable"].anatomy.scored.faces)) in err
    err = _refused(capsys, ["render", "--coverage", str(tmp_path), "--still", str(tmp_path / "x.png")], tmp_path)
    assert "phantom-1_steerable.ply" in err and "other.ply" in err


def test_a_trajectory_failing_in_playback_leaves_no_video(gl, tmp_path, capsys):
    (tmp_path / "far.csv").write_text("t_s,tendon_mm\n0,0\n1,5\n", encoding="utf-8")
    err = _refused(capsys, ["render", "--trajectory", str(tmp_path / "far.csv"), "--out", str(tmp_path / "x.mp4"),
                            "--fps", str(FPS), *SIZE], tmp_path)
    assert "tendon_mm = 5" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["far.csv"]


def test_unknown_camera_is_refused_by_argparse(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["render", "--camera", "side", "--out", str(tmp_path / "x.mp4")])
    assert exc.value.code == 2 and "invalid choice" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("fiber, words", [("angled:95", "in (0, 90]"), ("bent", "is not allowed")])
def test_bad_fiber_is_refused_by_argparse(tmp_path, capsys, fiber, words):
    with pytest.raises(SystemExit) as exc:
        main(["render", "--fiber", fiber, "--still", str(tmp_path / "x.png")])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and words in err and err.count("\n") == 1
    assert not list(tmp_path.iterdir())


def test_tendon_past_full_closure_is_refused(tmp_path, capsys):
    err = _refused(capsys, ["render", "--sheath-only", "--dl-mm", "2.5", "--still", str(tmp_path / "s.png")],
                   tmp_path)
    assert "2.5 mm" in err and "full closure" in err


@pytest.mark.parametrize("argv, message", [
    (["--out", "{tmp}/video.avi"], "must end in .mp4"),
    (["--still", "{tmp}/still.jpg"], "must end in .png"),
    (["--out", "{tmp}/video.mp4", "--width", "161"], "--width 161 is not allowed: a video's sides must be even"),
    (["--out", "{tmp}/video.mp4", "--width", "0"], "--width 0 is not allowed"),
    (["--still", "{tmp}/still.png", "--height", "0"], "--height 0 is not allowed"),
    (["--out", "{tmp}/video.mp4", "--still", "{tmp}/still.png"], "one of --out"),
    (["--still", "{tmp}/still.png", "--time-s", "99"], "must be in [0, 10] s"),
    (["--still", "{tmp}/still.png", "--fps", "5"], "--fps is for videos"),
    (["--sheath-only", "--dl-mm", "0.5", "--still", "{tmp}/s.png", "--camera", "external"], "--camera does not"),
    (["--sheath-only", "--still", "{tmp}/s.png"], "needs --dl-mm"),
    (["--dl-mm", "0.5", "--still", "{tmp}/s.png"], "needs --sheath-only"),
    (["--out", "{tmp}/video.mp4", "--trajectory", "{tmp}/none.toml"], "does not exist"),
])
def test_bad_flags_are_refused_before_any_work(tmp_path, capsys, argv, message):
    err = _refused(capsys, ["render", *(a.format(tmp=tmp_path) for a in argv)], tmp_path)
    assert message in err
