"""`larynx-sim actuate`: joint values <-> motor turns of the actuation unit."""

from __future__ import annotations

import argparse
import math

from larynx_sim.models.errors import LarynxSimError
from larynx_sim.sim.cli.options import add_design_option, print_json

_JOINT_FLAGS = ("dl_mm", "advance_mm", "roll_deg")
_TURN_FLAGS = ("translation_turns", "rotation_turns", "bending_turns")


def register(subparsers) -> None:
    """Add the `actuate` subcommand."""
    p = subparsers.add_parser(
        "actuate", help="motor turns of the actuation unit for a tendon, advance and roll (or back)",
        description="The actuation unit of the paper (section III-B): lead screw 1.60 mm per turn over "
                    "17.0 mm of travel, rotation gear motor : collet = 7 : 4 (7 motor turns per 4 sheath "
                    "turns), tendon on a bobbin on the bending motor's shaft. Prints the motor turns for "
                    "the given joints, or with --from-turns the joints for given motor turns, and the joint "
                    "speed limits of the motors. Assumptions (not in the paper): bobbin radius 2.0 mm, "
                    "no-load motor speed 2.0 turns/s.")
    p.add_argument("--dl-mm", type=float, help="tendon displacement [mm], 0 to full closure (default 0)")
    p.add_argument("--advance-mm", type=float, help="carriage advance from its proximal stop [mm], 0-17 (default 0)")
    p.add_argument("--roll-deg", type=float, help="sheath roll [deg], any value: slip ring (default 0)")
    p.add_argument("--from-turns", action="store_true",
                   help="the inverse: joints from --translation-turns, --rotation-turns, --bending-turns")
    p.add_argument("--translation-turns", type=float, help="translation motor turns (with --from-turns; default 0)")
    p.add_argument("--rotation-turns", type=float, help="rotation motor turns (with --from-turns; default 0)")
    p.add_argument("--bending-turns", type=float, help="bending motor turns (with --from-turns; default 0)")
    p.add_argument("--bobbin-radius-mm", type=float, default=2.0,
                   help="tendon bobbin radius [mm] (default 2.0, an assumption: not given in the paper)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    add_design_option(p)
    p.set_defaults(handler=cmd_actuate)


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def cmd_actuate(args: argparse.Namespace) -> int:
    from larynx_sim.models.sheath.actuation import ActuationUnit
    from larynx_sim.models.sheath.design_file import load_design

    mode, other = (_TURN_FLAGS, _JOINT_FLAGS) if args.from_turns else (_JOINT_FLAGS, _TURN_FLAGS)
    stray = [_flag(name) for name in other if getattr(args, name) is not None]
    if stray:
        raise LarynxSimError(f"{stray[0]} is not allowed {'with' if args.from_turns else 'without'} --from-turns")
    if not (math.isfinite(args.bobbin_radius_mm) and 0.1 <= args.bobbin_radius_mm <= 50.0):
        raise LarynxSimError(f"--bobbin-radius-mm {args.bobbin_radius_mm:g} is not allowed: must be in [0.1, 50] mm")
    unit = ActuationUnit(bobbin_radius=args.bobbin_radius_mm * 1e-3, sheath=load_design(args.design).sheath)
    values = [0.0 if getattr(args, name) is None else getattr(args, name) for name in mode]
    if args.from_turns:
        joints = unit.joints_from_turns(*values)
    else:
        joints = unit.check_joints(values[0] * 1e-3, values[1] * 1e-3, math.radians(values[2]))
    turns = unit.motor_turns(joints.tendon, joints.advance, joints.roll)
    rates = unit.joint_rates()
    document = {
        "dl_mm": joints.tendon * 1e3, "advance_mm": joints.advance * 1e3, "roll_deg": math.degrees(joints.roll),
        "translation_motor_turns": turns.translation, "rotation_motor_turns": turns.rotation,
        "bending_motor_turns": turns.bending,
        "max_rates": {"tendon_mm_per_s": rates.tendon * 1e3, "advance_mm_per_s": rates.advance * 1e3,
                      "roll_deg_per_s": math.degrees(rates.roll)},
        "unit": {"lead_mm_per_turn": unit.lead * 1e3, "travel_mm": unit.travel * 1e3,
                 "gear_motor_turns_per_collet_turn": unit.gear_ratio, "bobbin_radius_mm": unit.bobbin_radius * 1e3,
                 "tendon_full_closure_mm": unit.tendon_travel * 1e3,
                 "no_load_speed_turns_per_s": {"translation": unit.translation_speed,
                                               "rotation": unit.rotation_speed, "bending": unit.bending_speed}},
    }
    if args.json:
        from larynx_sim.models.files.provenance import versions

        print_json(dict(document, versions=versions()))
        return 0
    print(f"joints:  dl {document['dl_mm']:.4f} mm   advance {document['advance_mm']:.4f} mm   "
          f"roll {document['roll_deg']:.3f} deg")
    print(f"translation motor {turns.translation:10.4f} turns   (lead screw {unit.lead * 1e3:g} mm/turn, "
          f"travel 0-{unit.travel * 1e3:g} mm)")
    print(f"rotation motor    {turns.rotation:10.4f} turns   (motor : collet = 7 : 4)")
    print(f"bending motor     {turns.bending:10.4f} turns   (bobbin radius {unit.bobbin_radius * 1e3:g} mm, "
          f"full closure {unit.tendon_travel * 1e3:.4f} mm)")
    print(f"max rates (no-load motor speeds): tendon {rates.tendon * 1e3:.2f} mm/s, advance "
          f"{rates.advance * 1e3:.2f} mm/s, roll {math.degrees(rates.roll):.1f} deg/s")
    return 0
