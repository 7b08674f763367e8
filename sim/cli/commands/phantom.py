"""`larynx-sim phantom`: tissue reached in the phantom experiment, from tracked tip poses."""

from __future__ import annotations

import argparse
import json
import math
import sys

from larynx_sim.sim.cli.options import (
    add_anatomy_options,
    add_output_folder_option,
    announce_cost,
    print_json,
    scene_description,
)


def _poses_csv(poses) -> bytes:
    """The mesh-frame poses as CSV text (mm), the columns of the input."""
    from larynx_sim.models.endoscope.tracked_poses import CAMERA_COLUMNS, TIP_COLUMNS

    columns = list(TIP_COLUMNS) + (list(CAMERA_COLUMNS) if poses.camera_positions is not None else [])
    lines = [",".join(columns)]
    for i in range(len(poses.positions)):
        values = list(poses.positions[i] * 1e3) + list(poses.directions[i])
        if poses.camera_positions is not None:
            values += list(poses.camera_positions[i] * 1e3) + list(poses.camera_directions[i])
        lines.append(",".join(repr(float(v)) for v in values))
    return ("\n".join(lines) + "\n").encode("utf-8")


def cmd_phantom(args: argparse.Namespace) -> int:
    from larynx_sim.analysis.coverage_map import coverage_areas, write_coverage_ply
    from larynx_sim.analysis.registration import load_registration
    from larynx_sim.analysis.tables import format_table
    from larynx_sim.models.endoscope.tracked_poses import read_tip_poses
    from larynx_sim.models.errors import ParameterError
    from larynx_sim.models.files.atomic_files import (
        atomic_write_bytes,
        atomic_write_text,
        check_output_folder,
        staged_folder,
    )
    from larynx_sim.models.files.provenance import versions
    from larynx_sim.models.sheath.design import Design
    from larynx_sim.sim.cli.options import default_output
    from larynx_sim.sim.coverage.outputs import missing_pictures, render_picture
    from larynx_sim.sim.coverage.phantom_experiment import SECONDS_PER_RAY, PhantomParams, run_phantom_experiment
    from larynx_sim.sim.scene.builder import load_scene_anatomy

    if not args.anatomy:
        raise ParameterError("--anatomy is required: the printed phantom's mesh (phantom-1, phantom-2, a folder "
                             "or a mesh file)")
    out = check_output_folder(args.out or default_output("phantom"))
    Design().check_beam_cone("steerable", math.radians(args.divergence_deg))  # the sheath's fiber's cone at most
    params = PhantomParams(rays=args.rays, divergence=math.radians(args.divergence_deg),
                           laser_range=args.laser_range_mm * 1e-3, seed=args.seed)
    matrix = load_registration(args.registration)
    poses = read_tip_poses(args.tip_poses).transformed(matrix)
    anatomy = load_scene_anatomy(scene_description(args, args.anatomy, "steerable", Design()))
    rays = len(poses.positions) * params.rays
    announce_cost("phantom", rays * SECONDS_PER_RAY, f"{len(poses.positions)} tip poses x {params.rays} rays")
    bar = None
    if sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(poses.positions), desc="phantom poses", unit="pose", file=sys.stderr)
    try:
        run = run_phantom_experiment(anatomy, poses, params, progress=bar.update if bar else None)
    finally:
        if bar:
            bar.close()
    areas = coverage_areas(anatomy.scored, run.covered, anatomy.scored_regions, anatomy.region_names)
    if run.outside_bounds:
        print(f"larynx-sim phantom: warning: {run.outside_bounds} of {len(poses.positions)} tip positions lie "
              f"outside the mesh's bounding box: check the registration", file=sys.stderr)
    matrix_mm = matrix.copy()
    matrix_mm[:3, 3] *= 1e3
    document = {
        "anatomy": anatomy.name, "poses": len(poses.positions), "poses_reaching": run.poses_reaching,
        "camera_check": run.camera_check, **areas,
        "parameters": {"rays_per_pose": params.rays, "divergence_deg": args.divergence_deg,
                       "laser_range_mm": args.laser_range_mm, "seed": params.seed, "ray_backend": params.backend,
                       "registration": str(args.registration), "registration_matrix_mm": matrix_mm.tolist(),
                       "tip_poses": str(args.tip_poses), "anatomy_source": anatomy.source},
        "versions": versions(),
    }
    stem = f"{anatomy.name}_phantom"
    with staged_folder(out) as staging:
        atomic_write_bytes(staging / "tip_poses_mesh.csv", _poses_csv(poses))
        write_coverage_ply(staging / f"{stem}.ply", anatomy.scored, run.hits, run.covered)
        document["pictures"] = {f"{stem}.png": render_picture(staging / f"{stem}.png", anatomy.scored, run.covered)}
        atomic_write_text(staging / "phantom.json", json.dumps(document, indent=2) + "\n")
    missing = missing_pictures(document["pictures"])
    if missing:  # no GL on this machine: everything but the picture
        print(f"larynx-sim phantom: warning: {missing} (recorded in phantom.json; the rest is written)",
              file=sys.stderr)
    if args.json:
        print_json(document)
        return 0
    print(f"{anatomy.name}: {len(poses.positions)} tip poses ({run.poses_reaching} reach tissue), "
          f"camera check: {run.camera_check}")
    rows = [[name, f"{r['area_cm2']:.4f}", f"{r['scored_area_cm2']:.4f}"] for name, r in areas["regions"].items()]
    rows.append(["total", f"{areas['area_cm2']:.4f}", f"{areas['scored_area_cm2']:.4f}"])
    print(format_table(["region", "reached_cm2", "scored_cm2"], rows))
    print(f"\nwrote {out}/ (phantom.json, tip_poses_mesh.csv, {stem}.ply, {stem}.png)")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "phantom", help="tissue reached from tip poses tracked in the printed phantom",
        description="Map tip poses measured in the phantom frame into the mesh frame with the registration "
                    "(T.json from `larynx-sim register`), cast the coverage run's laser cone from each and "
                    "report the tissue reached in cm2, total and per region. POSES.csv: x_mm,y_mm,z_mm,dx,dy,dz "
                    "(tip position, beam direction), optionally cam_x_mm,cam_y_mm,cam_z_mm,cam_dx,cam_dy,cam_dz "
                    "(endoscope camera position and view direction): with them a hit counts only where that "
                    "camera sees it. Writes phantom.json, the mesh-frame poses, a PLY map and a picture to DIR.")
    add_anatomy_options(p)
    p.add_argument("--registration", required=True, metavar="T.json", help="phantom -> mesh transform (mm)")
    p.add_argument("--tip-poses", required=True, metavar="POSES.csv", help="tracked tip poses, phantom frame (mm)")
    p.add_argument("--rays", type=int, default=1_000, help="laser rays per pose (default 1000)")
    p.add_argument("--divergence-deg", type=float, default=60.0,
                   help="full beam divergence [deg] (default 60: 2 asin(NA) of the sheath's FP200ERT fiber)")
    p.add_argument("--laser-range-mm", type=float, default=3.0, help="laser range [mm] (default 3)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the rays (default 0)")
    add_output_folder_option(p, default="results/phantom-<timestamp>/")
    p.add_argument("--json", action="store_true", help="print the JSON document instead of the table")
    p.set_defaults(handler=cmd_phantom)
