"""MP4 videos and PNG stills: H.264 decoded back by PyAV (and OpenCV), the mp4v fallback, atomic writes,
argument checks."""

import itertools

import av
import cv2
import numpy as np
import pytest

from larynx_sim.models.errors import ParameterError
from larynx_sim.sim.render import video
from larynx_sim.sim.render.video import CODECS, choose_codec, h264_encoder, write_still, write_video

W, H, N = 160, 120, 12


def _read_all(path):
    capture = cv2.VideoCapture(str(path))
    try:
        count = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
        frames = []
        while True:
            ok, frame = capture.read()
            if not ok:
                break
            frames.append(frame[:, :, ::-1])  # BGR -> RGB
    finally:
        capture.release()
    return count, frames


def _decode(path):
    """Codec name, pixel format, container frame count and the decoded RGB frames (PyAV)."""
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        frames = [frame.to_ndarray(format="rgb24") for frame in container.decode(stream)]
        return stream.codec_context.name, stream.codec_context.pix_fmt, stream.frames, frames


def _moving_square(n, width=W, height=H):
    """RGB frames of a white square moving right on a dark-blue ground."""
    for i in range(n):
        frame = np.zeros((height, width, 3), dtype=np.uint8)
        frame[..., 2] = 90
        x = 8 + 8 * i
        frame[40:80, x:x + 30] = 255
        yield frame


def _folder_is(folder, names):
    assert sorted(p.name for p in folder.iterdir()) == sorted(names)  # no temp file left


def test_video_of_the_moving_sheath_reads_back(phantom_scenes, tmp_path):
    from larynx_sim.sim.render.scene_renderer import RenderError, SceneRenderer

    built = phantom_scenes["steerable"]
    data = built.new_data()
    q = built.start_configuration.copy()
    q[3], q[5] = 1.2e-3, 5e-3  # bent, advanced; the fiber roll turns it through half a turn

    def frames(renderer):
        for roll in np.linspace(0.0, np.pi, N):
            q[4] = roll
            built.configurator.apply(data, q)
            yield renderer.render(data)

    try:
        renderer = SceneRenderer(built, W, H, camera="external")
    except RenderError as exc:
        pytest.skip(f"offscreen rendering unavailable: {exc}")
    with renderer:
        info = write_video(tmp_path / "roll.mp4", frames(renderer), fps=10, width=W, height=H)
    assert (info.frames, info.width, info.height, info.fps) == (N, W, H, 10.0)
    assert info.codec == "h264" and info.duration_s == pytest.approx(1.2)
    _folder_is(tmp_path, ["roll.mp4"])
    codec, _, count, decoded = _decode(info.path)
    assert codec == "h264" and count == N and len(decoded) == N
    assert all(frame.shape == (H, W, 3) and frame.std() > 10.0 for frame in decoded)
    changes = [np.abs(a.astype(int) - b).mean() for a, b in itertools.pairwise(decoded)]
    assert min(changes) > 0.05


def test_video_is_h264_yuv420p_and_frames_survive_encoding(tmp_path):
    source = list(_moving_square(N))
    info = write_video(tmp_path / "square.mp4", iter(source), fps=25.0, width=W, height=H)
    assert CODECS[0] == info.codec == choose_codec(W, H) == "h264"  # the PyAV wheels ship libx264
    assert info.encoder.startswith(h264_encoder(W, H)) and "PyAV" in info.encoder
    codec, pix_fmt, count, decoded = _decode(info.path)
    assert (codec, pix_fmt, count, len(decoded)) == ("h264", "yuv420p", N, N)
    assert all(frame.shape == (H, W, 3) for frame in decoded)
    for original, frame in zip(source, decoded):
        assert np.abs(original.astype(int) - frame).mean() < 6.0  # lossy, but the same picture
    count, by_opencv = _read_all(info.path)  # OpenCV's wheels decode H.264 too
    assert count == N and len(by_opencv) == N


def test_a_non_integer_frame_rate_is_kept(tmp_path):
    info = write_video(tmp_path / "slow.mp4", _moving_square(3), fps=12.5, width=W, height=H)
    with av.open(str(info.path)) as container:
        assert container.streams.video[0].average_rate == 12.5
    assert info.duration_s == pytest.approx(0.24)


def test_without_h264_it_falls_back_to_mp4v_with_one_warning(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(video, "H264_ENCODERS", ("no-such-encoder",))
    assert h264_encoder(W, H) is None and choose_codec(W, H) == "mp4v"
    info = write_video(tmp_path / "old.mp4", _moving_square(N), fps=25, width=W, height=H)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("warning:") and "mp4v" in err and "no-such-encoder" in err
    assert info.codec == "mp4v" and info.encoder.startswith("OpenCV")
    codec, _, _, decoded = _decode(info.path)
    assert codec == "mpeg4" and len(decoded) == N and decoded[0].shape == (H, W, 3)
    _folder_is(tmp_path, ["old.mp4"])
    with pytest.raises(ParameterError, match=r"frame 1 has shape"):
        write_video(tmp_path / "bad.mp4", [next(_moving_square(1)), np.zeros((H, W), np.uint8)], fps=25,
                    width=W, height=H)
    _folder_is(tmp_path, ["old.mp4"])


def test_a_bad_frame_leaves_no_file(tmp_path):
    def frames():
        yield from _moving_square(2)
        yield np.zeros((H, W), dtype=np.uint8)

    with pytest.raises(ParameterError, match=r"frame 2 has shape \(120, 160\)"):
        write_video(tmp_path / "bad.mp4", frames(), fps=25, width=W, height=H)
    _folder_is(tmp_path, [])


def test_video_arguments_are_checked(tmp_path):
    frames = list(_moving_square(1))
    for kwargs, words in (({"fps": 0}, "fps 0 is not allowed"), ({"fps": float("nan")}, "fps nan"),
                          ({"width": 161}, "width 161 is not allowed: a video's sides must be even"),
                          ({"height": 119}, "height 119 is not allowed: a video's sides must be even"),
                          ({"height": -2}, "height -2 is not allowed: must be an integer 1 to")):
        args = {"fps": 25, "width": W, "height": H, **kwargs}
        with pytest.raises(ParameterError, match=words):
            write_video(tmp_path / "v.mp4", frames, **args)
    with pytest.raises(ParameterError, match="at least one frame"):
        write_video(tmp_path / "v.mp4", [], fps=25, width=W, height=H)
    with pytest.raises(ParameterError, match="must end in .mp4"):
        write_video(tmp_path / "v.avi", frames, fps=25, width=W, height=H)
    _folder_is(tmp_path, [])


def test_still_round_trip(tmp_path):
    frame = next(_moving_square(1))
    path = write_still(tmp_path / "still.png", frame)
    assert path == tmp_path / "still.png"
    assert np.array_equal(cv2.imread(str(path))[:, :, ::-1], frame)  # PNG is lossless
    with pytest.raises(ParameterError, match="must be \\(H, W, 3\\) uint8 RGB"):
        write_still(tmp_path / "bad.png", frame.astype(np.float32))
    with pytest.raises(ParameterError, match="must end in .png"):
        write_still(tmp_path / "still.jpg", frame)
    _folder_is(tmp_path, ["still.png"])
