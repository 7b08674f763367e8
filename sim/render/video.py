"""MP4 videos and PNG stills from RGB frames, written atomically.

`write_video` encodes H.264 (yuv420p, which browsers and slide software play) through
PyAV's FFmpeg with the first of `H264_ENCODERS` that encodes and decodes back a probe
clip of the frame size (checked once per process, encoder and size; the PyAV wheels
ship libx264). Where none works (a PyAV build without an H.264 encoder, or no PyAV), it
falls back to MPEG-4 Part 2 (`mp4v`) through OpenCV, which VLC, mpv and ffplay open but
most web browsers do not, and says so in one line on stderr. `VideoInfo.codec` says
which was used ("h264" or "mp4v"), `VideoInfo.encoder` by what. yuv420p stores colour
at half resolution, so odd widths and heights are refused (not padded): a padded video
would not be the size asked for. Frames go to a temporary file in the target folder
(models.files.atomic_files) that is renamed onto the target when the last frame is in, so an
error (a bad frame, a full disk) leaves nothing behind.
"""

from __future__ import annotations

from collections.abc import Iterable
import contextlib
from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache
import io
import math
import numbers
import os
from pathlib import Path
import sys
import tempfile

import cv2
import numpy as np

from larynx_sim.models.errors import LarynxSimError, ParameterError
from larynx_sim.models.files.atomic_files import atomic_path, atomic_write_bytes

try:
    import av
except ImportError:  # a dependency, but the OpenCV fallback still writes a video without it
    av = None

CODECS = ("h264", "mp4v")  # preference order: H.264 (PyAV), then MPEG-4 Part 2 (OpenCV)
H264_ENCODERS = ("libx264", "libopenh264", "h264")  # PyAV encoder names, tried in order
FALLBACK_FOURCC = "mp4v"
MAX_FPS = 1000.0
_PROBE_LEVELS = (0, 128, 255)  # grey probe frames


@dataclass(frozen=True)
class VideoInfo:
    """A written video: path, frames, fps [1/s], width and height [px], codec ("h264" or
    "mp4v") and the encoder that wrote it (e.g. "libx264 (PyAV 18.1.1)")."""

    path: Path
    frames: int
    fps: float
    width: int
    height: int
    codec: str
    encoder: str = ""

    @property
    def duration_s(self) -> float:
        """Playing time [s]."""
        return self.frames / self.fps


@contextlib.contextmanager
def _quiet_stderr():
    """Silence file descriptor 2 (FFmpeg's own log lines on a failed encoder probe)."""
    saved = os.dup(2)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def check_video_args(fps, width, height, names: tuple[str, str] = ("width", "height")) -> tuple[float, int, int]:
    """fps [1/s] in (0, MAX_FPS]; width and height [px] as sim.render.offscreen.check_image_size
    allows them, and even."""
    from larynx_sim.sim.render.offscreen import check_image_size

    if isinstance(fps, bool) or not isinstance(fps, numbers.Real) or not (math.isfinite(fps)
                                                                        and 0.0 < fps <= MAX_FPS):
        raise ParameterError(f"fps {fps!r} is not allowed: must be > 0 and <= {MAX_FPS:g} [1/s]")
    width, height = check_image_size(width, height, names)
    for name, value in zip(names, (width, height)):
        if value % 2:
            raise ParameterError(f"{name} {value} is not allowed: a video's sides must be even [px] "
                                 "(H.264 yuv420p stores colour at half resolution)")
    return float(fps), width, height


def _frame_rate(fps: float) -> Fraction:
    """fps [1/s] as the exact-enough fraction a container time base needs."""
    return Fraction(fps).limit_denominator(1001 * 1000)


def _encode_h264(target, encoder: str, frames: Iterable[np.ndarray], fps: float, width: int, height: int) -> int:
    """Encode RGB `frames` into `target` (a path or binary file) as H.264 yuv420p MP4; the frame count."""
    container = av.open(target if isinstance(target, io.IOBase) else str(target), mode="w", format="mp4")
    try:
        stream = container.add_stream(encoder, rate=_frame_rate(fps))
        stream.width, stream.height, stream.pix_fmt = width, height, "yuv420p"
        count = 0
        for count, frame in enumerate(frames, start=1):
            rgb = _frame_rgb(frame, count - 1, width, height)
            container.mux(stream.encode(av.VideoFrame.from_ndarray(rgb, format="rgb24")))
        if count:
            container.mux(stream.encode(None))  # flush the encoder's delayed frames
    finally:
        container.close()
    return count


@lru_cache(maxsize=32)
def _h264_works(encoder: str, width: int, height: int) -> bool:
    """Whether PyAV's `encoder` writes a 3-frame H.264 probe clip of this size that decodes back."""
    if av is None:
        return False
    try:
        av.codec.Codec(encoder, "w")
        buffer = io.BytesIO()
        probe = (np.full((height, width, 3), level, dtype=np.uint8) for level in _PROBE_LEVELS)
        _encode_h264(buffer, encoder, probe, 25.0, width, height)
        buffer.seek(0)
        with av.open(buffer, mode="r") as clip:
            stream = clip.streams.video[0]
            decoded = [f.to_ndarray(format="rgb24") for f in clip.decode(stream)]
            name = stream.codec_context.name
    except (av.FFmpegError, ValueError, LarynxSimError, IndexError):
        return False
    return name == "h264" and len(decoded) == len(_PROBE_LEVELS) and decoded[0].shape == (height, width, 3)


def h264_encoder(width: int, height: int) -> str | None:
    """The first of H264_ENCODERS that works for this size here, or None."""
    return next((name for name in H264_ENCODERS if _h264_works(name, width, height)), None)


def _open_writer(path: Path, fourcc: str, fps: float, width: int, height: int):
    """An opened cv2.VideoWriter, or None where this codec cannot encode."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), fps, (width, height))
    if writer.isOpened():
        return writer
    writer.release()
    return None


@lru_cache(maxsize=16)
def _opencv_works(fourcc: str, width: int, height: int) -> bool:
    """Whether OpenCV's `fourcc` encodes a 3-frame probe clip of this size that reads back."""
    with tempfile.TemporaryDirectory(prefix="larynx-sim-video-") as folder, _quiet_stderr():
        probe = Path(folder) / "probe.mp4"
        writer = _open_writer(probe, fourcc, 25.0, width, height)
        if writer is None:
            return False
        for level in _PROBE_LEVELS:
            writer.write(np.full((height, width, 3), level, dtype=np.uint8))
        writer.release()
        if not probe.exists() or probe.stat().st_size == 0:
            return False
        capture = cv2.VideoCapture(str(probe))
        try:
            ok, frame = capture.read()
        finally:
            capture.release()
        return bool(ok and frame is not None and frame.shape == (height, width, 3))


def choose_codec(width: int, height: int) -> str:
    """The first of CODECS that works for this size here: "h264" where PyAV has an H.264
    encoder, else "mp4v" through OpenCV; LarynxSimError if neither does."""
    if h264_encoder(width, height) is not None:
        return "h264"
    if _opencv_works(FALLBACK_FOURCC, width, height):
        return FALLBACK_FOURCC
    raise LarynxSimError(f"no MP4 encoder works here: PyAV {_av_version()} has none of {', '.join(H264_ENCODERS)} "
                         f"and OpenCV {cv2.__version__} cannot write {FALLBACK_FOURCC}")


def _av_version() -> str:
    return "(not installed)" if av is None else av.__version__


def _frame_rgb(frame, index: int, width: int, height: int) -> np.ndarray:
    """Frame `index` as a contiguous (height, width, 3) uint8 RGB array; ParameterError otherwise."""
    arr = np.asarray(frame)
    if arr.shape != (height, width, 3) or arr.dtype != np.uint8:
        raise ParameterError(f"frame {index} has shape {arr.shape} and dtype {arr.dtype}: must be "
                             f"({height}, {width}, 3) uint8 RGB")
    return np.ascontiguousarray(arr)


def _write_opencv(tmp: Path, frames: Iterable[np.ndarray], fps: float, width: int, height: int) -> int:
    """Encode RGB `frames` into `tmp` as mp4v through OpenCV; the frame count."""
    writer = _open_writer(tmp, FALLBACK_FOURCC, fps, width, height)
    if writer is None:
        raise LarynxSimError(f"OpenCV could not open '{tmp}' for writing ({FALLBACK_FOURCC})")
    count = 0
    try:
        for count, frame in enumerate(frames, start=1):
            writer.write(np.ascontiguousarray(_frame_rgb(frame, count - 1, width, height)[:, :, ::-1]))
    finally:
        writer.release()
    return count


def write_video(path: str | os.PathLike, frames: Iterable[np.ndarray], fps: float, width: int,
                height: int) -> VideoInfo:
    """Write (height, width, 3) uint8 RGB `frames` as an MP4 at `fps` [1/s] to `path`,
    atomically; at least one frame; width and height even [px] (odd ones are refused).
    H.264 yuv420p, or mp4v with a warning on stderr where no H.264 encoder works.
    Returns what was written."""
    fps, width, height = check_video_args(fps, width, height)
    path = Path(path)
    if path.suffix.lower() != ".mp4":
        raise ParameterError(f"video path '{path}' is not allowed: must end in .mp4")
    codec = choose_codec(width, height)
    encoder = h264_encoder(width, height) if codec == "h264" else None
    if encoder is None:
        print(f"warning: no H.264 encoder works in PyAV {_av_version()} here (tried {', '.join(H264_ENCODERS)}): "
              f"'{path}' is MPEG-4 Part 2 ({FALLBACK_FOURCC}, OpenCV), which most web browsers do not play",
              file=sys.stderr)
    with atomic_path(path, suffix=".mp4") as tmp:
        if encoder is not None:
            count = _encode_h264(tmp, encoder, frames, fps, width, height)
        else:
            count = _write_opencv(tmp, frames, fps, width, height)
        if count == 0:
            raise ParameterError("a video needs at least one frame, got none")
        if not tmp.is_file() or tmp.stat().st_size == 0:
            raise LarynxSimError(f"the encoder wrote nothing to '{tmp}' ({codec})")
    used = f"{encoder} (PyAV {_av_version()})" if encoder is not None else f"OpenCV {cv2.__version__}"
    return VideoInfo(path=path, frames=count, fps=fps, width=width, height=height, codec=codec, encoder=used)


def write_still(path: str | os.PathLike, frame: np.ndarray) -> Path:
    """Write one (H, W, 3) uint8 RGB frame as a PNG at `path`, atomically."""
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ParameterError(f"still path '{path}' is not allowed: must end in .png")
    arr = np.asarray(frame)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8 or min(arr.shape[:2]) < 1:
        raise ParameterError(f"frame has shape {arr.shape} and dtype {arr.dtype}: must be (H, W, 3) uint8 RGB")
    ok, png = cv2.imencode(".png", np.ascontiguousarray(arr[:, :, ::-1]))
    if not ok:
        raise LarynxSimError(f"OpenCV could not encode the still for '{path}'")
    return atomic_write_bytes(path, png.tobytes())
