"""`larynx-sim register`: the phantom -> mesh transform from paired fiducials."""

from __future__ import annotations

import argparse
import json

import numpy as np

from larynx_sim.sim.cli.options import print_json


def cmd_register(args: argparse.Namespace) -> int:
    from larynx_sim.analysis.registration import read_fiducials_csv, register_points
    from larynx_sim.models.files.atomic_files import atomic_write_text, check_output_file

    if args.out:
        check_output_file(args.out)
    registration = register_points(read_fiducials_csv(args.phantom_fiducials, "phantom"),
                                   read_fiducials_csv(args.mesh_fiducials, "mesh"))
    from larynx_sim.models.files.provenance import versions

    document = dict(registration.to_json_dict(), versions=versions())
    if args.out:
        atomic_write_text(args.out, json.dumps(document, indent=2) + "\n")
    if args.json:
        print_json(document)
        return 0
    print("phantom -> mesh (x_mesh = T x_phantom), mm:")
    for row in np.array(document["matrix"]):
        print("  " + "  ".join(f"{v:12.6f}" for v in row))
    print(f"rotation {document['rotation_deg']:.3f} deg; FRE {document['fre_mm']:.4f} mm over "
          f"{len(document['fiducial_errors_mm'])} fiducials (each: "
          + ", ".join(f"{e:.4f}" for e in document["fiducial_errors_mm"]) + " mm)")
    if args.out:
        print(f"wrote {args.out}  (use with: larynx-sim phantom --registration {args.out} ...)")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "register", help="rigid transform phantom -> mesh from paired fiducials",
        description="Least-squares rigid transform (rotation and translation, no scale) that maps the "
                    "phantom fiducials onto the mesh ones, with the fiducial registration error (FRE, RMS). "
                    "Both CSVs have columns x_mm,y_mm,z_mm; row i of one is the same fiducial as row i of "
                    "the other; at least 4 pairs, not all on one line. --out T.json (or the --json output) "
                    "is the file `larynx-sim phantom --registration` reads.")
    p.add_argument("--phantom-fiducials", required=True, metavar="A.csv", help="fiducials in the phantom frame")
    p.add_argument("--mesh-fiducials", required=True, metavar="B.csv", help="the same fiducials in the mesh frame")
    p.add_argument("--out", metavar="T.json", help="also write the transform as JSON (matrix in mm, fre_mm)")
    p.add_argument("--json", action="store_true", help="print {\"matrix\": 4x4 [mm], \"fre_mm\", ...}")
    p.set_defaults(handler=cmd_register)
