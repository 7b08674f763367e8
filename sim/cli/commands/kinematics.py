"""`larynx-sim kinematics`: the analytic bend curve of a design, optionally against the
MuJoCo sheath."""

from __future__ import annotations

import argparse
import math

from larynx_sim.models.errors import LarynxSimError
from larynx_sim.sim.cli.options import add_design_option, print_json

MAX_KINEMATICS_STEPS = 10_000  # rows of the bend curve; with --compare-sim each is a settle (~0.5 ms)


def cmd_kinematics(args: argparse.Namespace) -> int:
    from larynx_sim.analysis.kinematics_report import format_kinematics_report, kinematics_report
    from larynx_sim.models.files.provenance import versions
    from larynx_sim.models.sheath.design_file import load_design
    from larynx_sim.models.sheath.kinematics import SheathKinematics
    from larynx_sim.models.units import mm_to_m

    design = load_design(args.design)
    closure_mm = SheathKinematics(design.sheath).tendon_full_closure * 1e3
    smallest = closure_mm / MAX_KINEMATICS_STEPS
    if not (math.isfinite(args.step_mm) and smallest <= args.step_mm):
        raise LarynxSimError(f"--step-mm {args.step_mm:g} is not allowed: must be >= {smallest:.3g} mm (at most "
                             f"{MAX_KINEMATICS_STEPS} steps to the design's full closure at {closure_mm:.4g} mm)")
    simulator = None
    if args.compare_sim:
        from larynx_sim.sim.physics.sheath_sim import SheathSimulator

        simulator = SheathSimulator(design)
    report = kinematics_report(design, step=mm_to_m(args.step_mm), simulator=simulator)
    if args.json:
        report["versions"] = versions()
        print_json(report)
    else:
        print(format_kinematics_report(report))
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("kinematics", help="analytic bend curve of a design (Swaney model)",
                       description="Neutral axis, max bend, min bend radius and the bend curve "
                                   "of the sheath, from the Swaney et al. 2017 model.")
    add_design_option(p)
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument("--compare-sim", action="store_true",
                   help="settle the MuJoCo sheath at every step and add phi_sim_deg, tip_error_mm")
    p.add_argument("--step-mm", type=float, default=0.1, help="tendon displacement step [mm] (default 0.1)")
    p.set_defaults(handler=cmd_kinematics)
