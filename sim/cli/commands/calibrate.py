"""`larynx-sim calibrate`: fit the bench measurements and write a calibration."""

from __future__ import annotations

import argparse
import json
import sys

from larynx_sim.sim.cli.options import add_design_option, add_output_folder_option, print_json


def cmd_calibrate(args: argparse.Namespace) -> int:
    from larynx_sim.analysis.calibration_fit import (
        calibration_plot_png,
        calibration_report,
        format_calibration_report,
        read_measurements,
    )
    from larynx_sim.models.files.atomic_files import (
        atomic_write_bytes,
        atomic_write_text,
        check_output_folder,
        staged_folder,
    )
    from larynx_sim.models.files.provenance import versions
    from larynx_sim.models.sheath.design_file import load_design
    from larynx_sim.sim.cli.options import default_output
    from larynx_sim.sim.physics.sheath_sim import SheathSimulator

    out = check_output_folder(args.out or default_output("calibration"))
    design = load_design(args.design)
    report, calibration = calibration_report(read_measurements(args.measurements, design), design, SheathSimulator)
    document = dict(report, versions=versions())
    with staged_folder(out) as staging:
        atomic_write_text(staging / "calibration.toml", calibration.to_toml())
        atomic_write_text(staging / "calibration.json", json.dumps(document, indent=2) + "\n")
        atomic_write_bytes(staging / "calibration.png", calibration_plot_png(report, design))
    for warning in report["warnings"]:
        print(f"larynx-sim calibrate: warning: {warning}", file=sys.stderr)
    if args.json:
        print_json(document)
    else:
        print(format_calibration_report(report))
        print(f"\nwrote {out}/ (calibration.toml, calibration.json, calibration.png); use it with "
              f"--calibration {out / 'calibration.toml'}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "calibrate", help="fit measured bending angles to tendon displacement",
        description="Least-squares fit phi = a dl + b over every row of MEASUREMENTS.csv (columns "
                    "trial,dl_mm,phi_deg); per-displacement mean and std over trials beside the nominal "
                    "simulator (analytic and MuJoCo). Writes calibration.toml (slope -> tendon gain, "
                    "intercept -> pre-curvature), calibration.json and calibration.png to DIR.")
    p.add_argument("measurements", metavar="MEASUREMENTS.csv", help="bench table: trial,dl_mm,phi_deg")
    add_output_folder_option(p, default="results/calibration-<timestamp>/")
    p.add_argument("--json", action="store_true", help="print the JSON document instead of the table")
    add_design_option(p)
    p.set_defaults(handler=cmd_calibrate)
