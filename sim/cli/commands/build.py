"""`larynx-sim build`: write a MuJoCo scene.xml with its assets (the sheath alone, or a
larynx scene)."""

from __future__ import annotations

import argparse

from larynx_sim.sim.cli.options import (
    add_anatomy_options,
    add_design_option,
    add_fiber_option,
    add_output_folder_option,
    format_configuration,
    scene_description,
)


def cmd_build(args: argparse.Namespace) -> int:
    from larynx_sim.models.files.atomic_files import check_output_folder
    from larynx_sim.models.scene import build_sheath_only_scene
    from larynx_sim.models.sheath.design_file import load_design
    from larynx_sim.sim.scene.files import write_scene

    check_output_folder(args.out)
    if args.sheath_only:
        path = write_scene(build_sheath_only_scene(load_design(args.design)), args.out)
    else:
        from larynx_sim.sim.scene.builder import build

        built = build(scene_description(args, args.anatomy or "phantom-1", args.fiber, load_design(args.design)))
        origin = "reused from cache" if built.hulls.from_cache else "computed and cached"
        print(f"collision hulls: {len(built.hulls.hulls)} convex pieces, {origin} ({built.hulls.key[:12]})")
        print("start keyframe q: " + format_configuration(built.start_configuration))
        path = write_scene(built.spec, args.out)
    print(f"wrote {path}  (open with: python -m mujoco.viewer --mjcf {path})")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("build", help="write a MuJoCo scene.xml",
                       description="Write DIR/scene.xml and DIR/assets/; it reloads with "
                                   "mujoco.MjModel.from_xml_path and opens in python -m mujoco.viewer.")
    p.add_argument("--sheath-only", action="store_true", help="the sheath alone on a plain background")
    add_fiber_option(p)
    add_output_folder_option(p)
    add_anatomy_options(p)
    add_design_option(p)
    p.set_defaults(handler=cmd_build)
