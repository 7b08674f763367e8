"""`larynx-sim render`: MP4 videos and PNG stills of a trajectory played with physics, and
side-on stills of the sheath alone.

    larynx-sim render --camera external --out scan.mp4            # phantom-1, phantom-scan
    larynx-sim render --trajectory moves.csv --still end.png       # the trajectory's last instant
    larynx-sim render --fiber angled:30 --still side.png           # a side-firing fiber's beam and spot
    larynx-sim render --sheath-only --dl-mm 0.8 --still sheath.png # prints its mm per pixel

Scene mode plays the trajectory (sim.physics.trajectory.play) with the rate-limited controller and
renders one frame per 1 / fps [s] (sim.render.scene_renderer.SceneRenderer), streamed into the video
writer so memory stays flat. `--still` renders the instant `--time-s` instead (default: the
trajectory's end), rounded to the physics step: the same picture as the video frame at that
time. `--coverage` draws a coverage map (a `larynx-sim coverage` folder or one PLY) on the
tissue. Every output is written to a temporary file and renamed, so nothing is half-written.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
import sys

import numpy as np

from larynx_sim.analysis.coverage_map import read_coverage_ply
from larynx_sim.models.endoscope.instrument_choice import parse_instrument
from larynx_sim.models.errors import InputFileError, ParameterError
from larynx_sim.models.files.atomic_files import check_output_file
from larynx_sim.sim.cli.options import (
    add_anatomy_options,
    add_calibration_option,
    add_design_option,
    add_fiber_option,
    announce_cost,
    scene_description,
)

DEFAULT_ANATOMY, DEFAULT_TRAJECTORY = "phantom-1", "phantom-scan"
DEFAULT_CAMERA, DEFAULT_FIBER = "endoscope", "steerable"
DEFAULT_FPS = 30.0
SCENE_SIZE, SHEATH_SIZE = (640, 480), (480, 560)  # [px] width, height
# Flags of scene mode only (dest, as written); --sheath-only refuses them.
_SCENE_FLAGS = (("anatomy", "--anatomy"), ("units", "--units"), ("entry_mm", "--entry-mm"),
                ("toward_mm", "--toward-mm"), ("trajectory", "--trajectory"), ("camera", "--camera"),
                ("out", "--out"), ("fps", "--fps"), ("time_s", "--time-s"), ("fiber", "--fiber"),
                ("no_beam", "--no-beam"), ("coverage", "--coverage"))
def coverage_mask(source: str, anatomy_name: str, fiber: str, n_faces: int) -> tuple[np.ndarray, Path]:
    """The covered faces of `source` (a coverage output folder, whose `<anatomy>_<fiber
    slug>.ply` is taken, e.g. phantom-1_angled30.ply, or a PLY file) and the file read;
    refused unless it has n_faces faces."""
    path = Path(source)
    if path.is_dir():
        path = path / f"{anatomy_name}_{parse_instrument(fiber).slug}.ply"
        if not path.is_file():
            found = ", ".join(sorted(p.name for p in Path(source).glob("*.ply"))) or "none"
            raise InputFileError(f"--coverage folder {source!r} has no {path.name} for {anatomy_name} with the "
                                 f"{fiber} fiber (PLY maps there: {found}); pass one with --coverage FILE.ply")
    covered = read_coverage_ply(path)
    if len(covered) != n_faces:
        raise ParameterError(f"coverage map {str(path)!r} has {len(covered)} faces but the scored surface of "
                             f"{anatomy_name} has {n_faces}: it is a map of another anatomy")
    return covered, path


def _check_flags(args: argparse.Namespace) -> None:
    if args.sheath_only:
        given = [flag for dest, flag in _SCENE_FLAGS if getattr(args, dest) not in (None, False)]
        if given:
            raise ParameterError(f"{given[0]} does not apply to --sheath-only (the sheath alone, side-on, at "
                                 "--dl-mm, written with --still FILE.png)")
        if args.dl_mm is None or args.still is None:
            raise ParameterError("--sheath-only needs --dl-mm X (tendon displacement [mm]) and --still FILE.png")
    else:
        if args.dl_mm is not None:
            raise ParameterError("--dl-mm needs --sheath-only (a trajectory gives the tendon in scene mode)")
        if (args.out is None) == (args.still is None):
            raise ParameterError("give one of --out FILE.mp4 (a video) and --still FILE.png (one frame)")
        if args.still is not None and args.fps is not None:
            raise ParameterError("--fps is for videos: --still renders --time-s to the physics step")
        if args.time_s is not None and args.still is None:
            raise ParameterError("--time-s needs --still FILE.png (a video plays the whole trajectory)")
    for flag, value, suffix in (("--out", args.out, ".mp4"), ("--still", args.still, ".png")):
        if value is not None:
            if Path(value).suffix.lower() != suffix:
                raise ParameterError(f"{flag} {value!r} is not allowed: must end in {suffix}")
            check_output_file(value, flag)


def _progress(args: argparse.Namespace, total: int, desc: str, unit: str):
    if args.quiet or not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr)


def cmd_render(args: argparse.Namespace) -> int:
    from larynx_sim.models.sheath.calibration import load_calibration
    from larynx_sim.models.sheath.design_file import load_design
    from larynx_sim.sim.render.offscreen import display_missing

    _check_flags(args)
    missing = display_missing()
    if missing is not None:  # the user's MUJOCO_GL: said before any work, in one line
        raise ParameterError(missing)
    design = load_design(args.design)
    calibration = load_calibration(args.calibration) if args.calibration else None
    if args.sheath_only:
        return _render_sheath(args, design, calibration)
    return _render_scene(args, design, calibration)


def _size(args: argparse.Namespace, default: tuple[int, int]) -> tuple[int, int]:
    """--width/--height [px]; the default only where not given (0 is refused)."""
    from larynx_sim.sim.render.offscreen import check_image_size

    return check_image_size(default[0] if args.width is None else args.width,
                            default[1] if args.height is None else args.height, ("--width", "--height"), ask_gl=True)


def _render_sheath(args: argparse.Namespace, design, calibration) -> int:
    from larynx_sim.sim.render.sheath_photo import write_sheath_still

    width, height = _size(args, SHEATH_SIZE)
    photo = write_sheath_still(args.still, design, args.dl_mm * 1e-3, width, height, calibration)
    print(f"wrote {args.still}: {width}x{height} side-on sheath at tendon {args.dl_mm:g} mm, "
          f"{photo.mm_per_px:.6g} mm per pixel, simulated bend {photo.phi_deg_sim:.2f} deg")
    return 0


def _render_scene(args: argparse.Namespace, design, calibration) -> int:
    import mujoco

    from larynx_sim.sim.physics.controller import calibrated_description
    from larynx_sim.sim.physics.trajectory import frame_times, load_trajectory, play
    from larynx_sim.sim.render.scene_renderer import SceneRenderer
    from larynx_sim.sim.render.video import check_video_args, write_video
    from larynx_sim.sim.scene.builder import build, load_scene_anatomy

    width, height = _size(args, SCENE_SIZE)
    fps = DEFAULT_FPS if args.fps is None else args.fps
    camera, fiber = args.camera or DEFAULT_CAMERA, args.fiber or DEFAULT_FIBER
    if args.out is not None:
        check_video_args(fps, width, height, ("--width", "--height"))
    trajectory = load_trajectory(args.trajectory or DEFAULT_TRAJECTORY)
    time_s = trajectory.duration if args.time_s is None else args.time_s
    if not (math.isfinite(time_s) and 0.0 <= time_s <= trajectory.duration):
        raise ParameterError(f"--time-s {time_s:g} is not allowed: must be in [0, {trajectory.duration:g}] s "
                             f"(the duration of {trajectory.name})")
    _check_work(trajectory, time_s if args.still is not None else trajectory.duration,
                None if args.still is not None else len(frame_times(trajectory, fps)), width * height)
    description = calibrated_description(scene_description(args, args.anatomy or DEFAULT_ANATOMY, fiber, design),
                                         calibration)
    covered = None
    if args.coverage is not None:
        anatomy = load_scene_anatomy(description)
        covered, _ = coverage_mask(args.coverage, anatomy.name, fiber, len(anatomy.scored.faces))
    built = build(description)
    where = f"{trajectory.name}, {fiber}, {camera} camera, mujoco {mujoco.__version__}"
    with SceneRenderer(built, width, height, camera=camera, beam=not args.no_beam, coverage=covered) as renderer:
        if args.still is not None:
            return _write_still(args, built, trajectory, time_s, calibration, renderer, where)
        bar = _progress(args, len(frame_times(trajectory, fps)), "render", "frame")

        def frames():
            for _, data in play(built, trajectory, fps, calibration=calibration):
                yield renderer.render(data)
                if bar is not None:
                    bar.update(1)

        try:
            info = write_video(args.out, frames(), fps, width, height)
        finally:
            if bar is not None:
                bar.close()
    print(f"wrote {info.path}: {info.frames} frames, {info.width}x{info.height}, {info.fps:g} fps, {info.codec}, "
          f"{info.duration_s:.2f} s ({where})")
    return 0


# Render's work (issue 24): at most PLAY_LIMIT_S of trajectory played with physics and
# MAX_FRAMES video frames; the estimate (STEP_S a physics step, FRAME_S plus PIXEL_S a
# pixel per frame: phantom-1, AMD EPYC, 2 logical cores, CPU GL) is said before
# a long run starts.
PLAY_LIMIT_S = 600.0
MAX_FRAMES = 36_000  # 20 min of video at 30 fps
MAX_FRAME_PIXELS = MAX_FRAMES * 640 * 480  # frames x pixels: the video's drawing, about 20 min here
STEP_S, FRAME_S, PIXEL_S = 135e-6, 5e-3, 1.0e-7


def _check_work(trajectory, played_s: float, frames: int | None, pixels: int) -> None:
    """ParameterError past PLAY_LIMIT_S or MAX_FRAMES; else the estimate where it is long."""
    if played_s > PLAY_LIMIT_S:
        what = "--time-s" if frames is None else f"the video of {trajectory.name}"
        raise ParameterError(f"{what} {played_s:g} s is not allowed: render plays at most {PLAY_LIMIT_S:g} s of "
                             f"trajectory ({PLAY_LIMIT_S / 1e-3:,.0f} physics steps, about "
                             f"{PLAY_LIMIT_S / 1e-3 * STEP_S:.0f} s here)")
    if frames is not None and frames > MAX_FRAMES:
        raise ParameterError(f"{frames} video frames are not allowed: at most {MAX_FRAMES} (a lower --fps or a "
                             "shorter trajectory)")
    if frames is not None and frames * pixels > MAX_FRAME_PIXELS:
        raise ParameterError(f"{frames} frames of {pixels / 1e6:.2g} megapixels are not allowed: at most "
                             f"{MAX_FRAME_PIXELS / 1e9:.1f} gigapixels of video (20 min at 640 x 480 and 30 fps), "
                             "about 20 min here")
    seconds = played_s / 1e-3 * STEP_S + (frames or 1) * (FRAME_S + pixels * PIXEL_S)
    what = f"{played_s:g} s of physics" + (f" and {frames} frames" if frames is not None else " and one frame")
    announce_cost("render", seconds, what)


def _write_still(args, built, trajectory, time_s: float, calibration, renderer, where: str) -> int:
    """Play up to time_s, rounded to the physics step, and write that frame."""
    from larynx_sim.sim.physics.trajectory import frame_times, play
    from larynx_sim.sim.render.video import write_still

    dt = built.model.opt.timestep
    steps = min(round(time_s / dt), len(frame_times(trajectory, 1.0 / dt)) - 1)
    bar = _progress(args, steps, "physics", "step")
    image, t = None, 0.0
    playing = play(built, trajectory, 1.0 / dt, calibration=calibration)
    try:
        for k, (t, data) in enumerate(playing):
            if bar is not None and k:
                bar.update(1)
            if k >= steps:
                image = renderer.render(data)
                break
    finally:
        playing.close()
        if bar is not None:
            bar.close()
    path = write_still(args.still, image)
    print(f"wrote {path}: {renderer.width}x{renderer.height} still at t = {t:.3f} s ({where})")
    return 0


def register(subparsers) -> None:
    """Add the `render` subcommand."""
    p = subparsers.add_parser(
        "render", help="MP4 video or PNG still of a trajectory played with physics; sheath-alone stills",
        description="Plays a keyframe trajectory with physics on the larynx scene and renders every frame "
                    "offscreen from the endoscope camera or from outside (the tissue cut open), with the "
                    "laser beam and optionally a coverage map; writes an MP4 (--out) or one PNG (--still). "
                    "With --sheath-only: the sheath alone, side-on against a plain background, at a tendon "
                    "displacement; prints the picture's mm per pixel (for measure-angle --mm-per-px).")
    add_anatomy_options(p)
    p.add_argument("--trajectory", metavar="FILE_OR_NAME",
                   help=f"shipped trajectory name or a .toml / .csv file (default {DEFAULT_TRAJECTORY})")
    p.add_argument("--camera", choices=["endoscope", "external"],
                   help=f"the scope's tip camera or a fixed outside view (default {DEFAULT_CAMERA})")
    p.add_argument("--out", metavar="FILE.mp4", help="write the video here")
    p.add_argument("--still", metavar="FILE.png", help="write one frame here instead of a video")
    p.add_argument("--time-s", type=float, metavar="T",
                   help="with --still: the instant [s], rounded to the physics step (default: the trajectory's end)")
    p.add_argument("--fps", type=float, help=f"video frames per second of trajectory time (default {DEFAULT_FPS:g})")
    p.add_argument("--width", type=int, help=f"picture width [px] (default {SCENE_SIZE[0]}; "
                                             f"--sheath-only {SHEATH_SIZE[0]})")
    p.add_argument("--height", type=int, help=f"picture height [px] (default {SCENE_SIZE[1]}; "
                                              f"--sheath-only {SHEATH_SIZE[1]})")
    add_fiber_option(p, default=None, help_default=DEFAULT_FIBER)
    add_calibration_option(p)
    add_design_option(p)
    p.add_argument("--no-beam", action="store_true", help="do not draw the laser beam and spot")
    p.add_argument("--coverage", metavar="DIR_OR_PLY",
                   help="draw covered faces green: a `larynx-sim coverage` output folder (its "
                        "<anatomy>_<fiber>.ply is used) or a coverage PLY of this anatomy")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--sheath-only", action="store_true",
                   help="render the sheath alone, side-on (needs --dl-mm and --still)")
    p.add_argument("--dl-mm", type=float, metavar="X", help="with --sheath-only: tendon displacement [mm]")
    p.set_defaults(handler=cmd_render)
