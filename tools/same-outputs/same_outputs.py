"""Run the README's main job and one small run of every subcommand into a folder, or
compare two such folders byte for byte (timings, the git revision and the dirty flag
aside). For a change that must not change behaviour: run it before and after.

    python tools/same-outputs/same_outputs.py run /tmp/before      # on the old checkout
    python tools/same-outputs/same_outputs.py run /tmp/after       # on the new one
    python tools/same-outputs/same_outputs.py compare /tmp/before /tmp/after

`run` takes about 2.5 minutes on 2 cores with the hull cache warm. It calls the
installed `larynx-sim`; each command's stdout, stderr and exit code are kept beside its
outputs. Inputs (bench CSV, fiducials, tip poses, two study files, a trajectory) are
written first (the study files and the trajectory are beside this script), the
same bytes every time.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import re
import subprocess
import sys

import numpy as np

HERE = Path(__file__).resolve().parent  # sweep.toml, optimize.toml, trajectory.csv
COMMANDS = {  # name -> arguments; {i} is the inputs folder
    "coverage": "coverage --out main --quiet",
    "kinematics": "kinematics --json",
    "kinematics-sim": "kinematics --compare-sim --json",
    "build-sheath": "build --sheath-only --out build-sheath",
    "build-anatomy": "build --anatomy phantom-1 --fiber steerable --out build-anatomy",
    "actuate": "actuate --dl-mm 0.5 --advance-mm 3 --roll-deg 20 --json",
    "actuate-back": "actuate --from-turns --translation-turns 1 --rotation-turns 0.5 --bending-turns 0.1 --json",
    "teleop": "teleop --print-keys",
    "render-video": "render --trajectory {i}/trajectory.csv --camera external --out video.mp4 --fps 10 --width 96 "
                    "--height 64 --quiet",
    "render-still": "render --trajectory {i}/trajectory.csv --still still.png --width 96 --height 64 --quiet",
    "render-sheath": "render --sheath-only --dl-mm 0.8 --still sheath.png",
    "measure-angle": "measure-angle sheath.png --json",
    "calibrate": "calibrate {i}/bench.csv --out calib --json",
    "register": "register --phantom-fiducials {i}/fid_ph.csv --mesh-fiducials {i}/fid_mesh.csv --out T.json --json",
    "phantom": "phantom --anatomy phantom-1 --registration T.json --tip-poses {i}/poses.csv --rays 300 --out phantom "
               "--json",
    "sweep": "sweep {i}/sweep.toml --out sweep --workers 1 --quiet",
    "optimize": "optimize {i}/optimize.toml --trials 2 --seed 1 --workers 1 --out opt --quiet",
    "report": "report main",
    "reach": "reach --target-mm 8,0,13.5 --radius-mm 1.5 --instrument steerable --configs 200 --rays 50 "
             "--refine-evaluations 40 --quiet --out reach",
    "coverage-strict": "coverage --protocol strict --anatomy phantom-2 --fiber angled:30 --configs 300 --rays 50 "
                       "--seeds 2 --out strict --quiet --json",
    "bench": "bench --only settle --json",
}
TIMING = re.compile(r"(timing|elapsed|wall|seconds|_s$|per_s|duration|runs_per)")
REVISION = re.compile(rb"\b[0-9a-f]{12,40}\b")


def _csv(path: Path, columns, rows) -> None:
    path.write_text("\n".join([",".join(columns)] + [",".join(repr(float(v)) for v in r) for r in rows]) + "\n",
                    encoding="utf-8")


def write_inputs(folder: Path) -> None:
    from scipy.spatial.transform import Rotation

    from larynx_sim.models.anatomy.phantom import build_phantom
    from larynx_sim.models.endoscope.tracked_poses import CAMERA_COLUMNS, TIP_COLUMNS

    folder.mkdir(parents=True)
    rng = np.random.default_rng(0)
    rows = [f"{t},{dl},{52 * dl + 10 + rng.normal(0, 0.5):.4f}" for t in range(1, 6)
            for dl in np.round(np.arange(0, 1.41, 0.2), 3)]
    (folder / "bench.csv").write_text("trial,dl_mm,phi_deg\n" + "\n".join(rows) + "\n", encoding="utf-8")
    anatomy = build_phantom("phantom-1")
    move = np.eye(4)
    move[:3, :3] = Rotation.from_euler("xyz", [20, -35, 110], degrees=True).as_matrix()
    move[:3, 3] = [0.04, -0.015, 0.1]
    to_phantom = lambda p: p @ move[:3, :3].T + move[:3, 3]  # noqa: E731
    _csv(folder / "fid_mesh.csv", ("x_mm", "y_mm", "z_mm"), anatomy.fiducials * 1e3)
    _csv(folder / "fid_ph.csv", ("x_mm", "y_mm", "z_mm"), to_phantom(anatomy.fiducials) * 1e3)
    centres = anatomy.scored.vertices[anatomy.scored.faces].mean(axis=1)
    tips, beams = [], []
    for name in ("ventricles", "vocal_folds_superior", "vocal_folds_inferior"):
        faces = np.flatnonzero(anatomy.scored_regions == anatomy.region_names.index(name))
        for face in faces[:: max(1, len(faces) // 3)][:3]:
            inward = -centres[face] * [1, 1, 0]
            inward /= np.linalg.norm(inward)
            tips.append(centres[face] + 1.5e-3 * inward)
            beams.append(-inward)
    tips, beams = np.array(tips), np.array(beams)
    cams, views = np.tile(anatomy.entry_point, (len(tips), 1)), np.tile(anatomy.entry_direction, (len(tips), 1))
    _csv(folder / "poses.csv", TIP_COLUMNS + CAMERA_COLUMNS,
         np.hstack([to_phantom(tips) * 1e3, beams @ move[:3, :3].T, to_phantom(cams) * 1e3, views @ move[:3, :3].T]))
    for name in ("sweep.toml", "optimize.toml", "trajectory.csv"):
        (folder / name).write_bytes((HERE / name).read_bytes())


def run(out: Path) -> int:
    if out.exists():
        raise SystemExit(f"{out} exists: give a new folder")
    inputs = out / "inputs"
    write_inputs(inputs)
    failed = []
    for name, args in COMMANDS.items():
        done = subprocess.run(["larynx-sim", *args.format(i="inputs").split()], cwd=out, capture_output=True)
        (out / f"{name}.stdout").write_bytes(done.stdout)
        (out / f"{name}.stderr").write_bytes(done.stderr)
        (out / f"{name}.rc").write_text(f"{done.returncode}\n", encoding="utf-8")
        print(f"{name:16s} exit {done.returncode}")
        failed += [name] if done.returncode else []
    return 1 if failed else 0


def _without_timings(value):
    if isinstance(value, dict):
        return {k: _without_timings(v) for k, v in value.items() if not TIMING.search(k) and k != "git_revision"}
    if isinstance(value, list):
        return [_without_timings(v) for v in value]
    return value


def same(a: Path, b: Path) -> bool:
    if a.read_bytes() == b.read_bytes():
        return True
    strip = lambda p: REVISION.sub(b"REV", p.read_bytes()).replace(b" (dirty: uncommitted changes)", b"")  # noqa: E731
    if strip(a) == strip(b):
        return True
    try:
        first, second = (json.loads(p.read_text(encoding="utf-8")) for p in (a, b))
        return _without_timings(first) == _without_timings(second)
    except (UnicodeDecodeError, json.JSONDecodeError):
        return False


def compare(a: Path, b: Path) -> int:
    files_a = {p.relative_to(a) for p in a.rglob("*") if p.is_file()}
    files_b = {p.relative_to(b) for p in b.rglob("*") if p.is_file()}
    differ = sorted(str(f) for f in files_a & files_b if not same(a / f, b / f))
    only = sorted(str(f) for f in files_a ^ files_b)
    print(f"{len(files_a & files_b)} files compared; differ: {differ or 'none'}; in one folder only: {only or 'none'}")
    return 1 if differ or only else 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="verb", required=True)
    sub.add_parser("run").add_argument("out", type=Path)
    p = sub.add_parser("compare")
    p.add_argument("a", type=Path)
    p.add_argument("b", type=Path)
    args = parser.parse_args()
    return run(args.out) if args.verb == "run" else compare(args.a, args.b)


if __name__ == "__main__":
    sys.exit(main())
