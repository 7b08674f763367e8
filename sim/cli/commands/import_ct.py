"""`larynx-sim import-ct SCAN --out DIR`: an anatomy folder from a CT (models.ct)."""

from __future__ import annotations

import argparse
import time

from larynx_sim.sim.cli.options import add_output_folder_option, print_json


def _seed(text: str | None):
    from larynx_sim.models.anatomy.loader import parse_triplet_mm

    return None if text is None else parse_triplet_mm(text, "--seed-mm")


def cmd_import_ct(args: argparse.Namespace) -> int:
    from pathlib import Path

    from larynx_sim.models.anatomy.loader import load_anatomy
    from larynx_sim.models.ct.anatomy_folder import ImportParams, import_airway, write_anatomy_folder
    from larynx_sim.models.files.atomic_files import check_output_folder, staged_folder
    from larynx_sim.models.files.provenance import versions

    if args.label_value is not None and args.label is None:
        from larynx_sim.models.errors import ParameterError

        raise ParameterError(f"--label-value {args.label_value} is not allowed without --label FILE (it names the "
                             "label of air in that segmentation)")
    params = ImportParams(threshold_hu=args.threshold_hu, seed_mm=_seed(args.seed_mm), label=args.label,
                          label_value=0 if args.label_value is None else args.label_value, edge_mm=args.edge_mm,
                          crop_below_mm=args.crop_below_mm,
                          crop_above_mm=args.crop_above_mm, series=args.series)
    out = check_output_folder(args.out)
    start = time.perf_counter()
    imported = import_airway(args.scan, params)
    name = Path(out).resolve().name
    with staged_folder(out) as staging:
        write_anatomy_folder(staging, name, imported)
        load_anatomy(str(staging))  # what every command will read: refuse to leave a folder they would not
    wall_s = time.perf_counter() - start
    s, axis = imported.source, imported.axis
    document = {"out": str(out), "source": s["file"], "sha256": s["sha256"],
                "threshold_hu": s.get("threshold_hu"), "threshold_method": s.get("threshold_method"),
                "label": s.get("label"), "component": s["component"], "component_volume_mm3": s["component_volume_mm3"],
                "airway_faces": len(imported.wall.faces), "scored_faces": len(imported.cropped.faces),
                "scored_area_cm2": round(float(imported.cropped.face_areas.sum()) * 1e4, 3),
                "centerline_mm": round(float(axis.arc[-1]) * 1e3, 1),
                "glottis_mm": [round(float(x), 2) for x in axis.glottis_point * 1e3],
                "glottis_area_mm2": round(axis.glottis_area * 1e6, 1), "wall_s": round(wall_s, 2),
                "versions": versions()}
    if args.json:
        print_json(document)
        return 0
    how = (f"threshold {s['threshold_hu']:g} HU ({s['threshold_method']})" if "threshold_hu" in s
           else f"label map {s['label']} (air = {s['label_value']})")
    print(f"{args.scan}: {s['kind']}, {' x '.join(map(str, s['size_voxels']))} voxels of "
          f"{' x '.join(f'{v:.3g}' for v in s['spacing_mm'])} mm, SHA-256 {s['sha256'][:12]}...")
    print(f"air: {how}; airway: {s['component']}, {s['component_volume_mm3'] / 1e3:.1f} cm3 "
          f"(of {s['air_components']} air components, {s['outside_air_components']} reach the image's sides)")
    print(f"surface: {document['airway_faces']} faces; centerline {document['centerline_mm']:.1f} mm; glottis at "
          f"{document['glottis_mm']} mm RAS, {document['glottis_area_mm2']:.1f} mm2")
    print(f"scored region: {s['crop_below_mm']:g} mm below to {s['crop_above_mm']:g} mm above the glottis, "
          f"{document['scored_area_cm2']:.2f} cm2, {document['scored_faces']} faces")
    print(f"wrote {out}/ (tissue.stl, tissue_cropped.stl, anatomy.toml) in {wall_s:.1f} s; "
          f"next: larynx-sim place --anatomy {out}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "import-ct", help="an anatomy folder from a CT scan (NRRD, NIfTI or DICOM)",
        description="Segment the airway of a CT and write an anatomy folder: tissue.stl (the airway wall closed into "
                    "a 2 mm solid), tissue_cropped.stl (the scored region between planes normal to the centerline "
                    "below and above the glottis) and anatomy.toml (the source's SHA-256, spacing, threshold, "
                    "component, versions; the centerline and glottis; a provisional endoscope pose for `place`). "
                    "Millimetres, RAS, as 3D Slicer writes its STL. The air/tissue threshold is the valley of the "
                    "scan's histogram between its air and soft-tissue peaks; the airway is the air component "
                    "that does not reach the image's sides and spans most of its superior axis.")
    p.add_argument("scan", metavar="SCAN", help="a NRRD or NIfTI file, or a folder of one DICOM series")
    add_output_folder_option(p)
    p.add_argument("--series", metavar="UID", help="the DICOM series to read, where the folder holds several")
    p.add_argument("--threshold-hu", type=float, metavar="HU",
                   help="air below this, in [-1024, 3071] HU (default: from the scan's histogram)")
    p.add_argument("--seed-mm", metavar="X,Y,Z", help="a point in the airway, RAS [mm]: picks its air component")
    p.add_argument("--label", metavar="FILE", help="an existing segmentation on the CT's grid instead of a threshold")
    p.add_argument("--label-value", type=int, default=None, metavar="V",
                   help="the label of air in --label (default 0: the lab's maps are 1 = tissue, 0 = air)")
    p.add_argument("--edge-mm", type=float, default=1.0, metavar="MM",
                   help="target edge of the surface's triangles after decimation (default 1.0, in [0.2, 5])")
    p.add_argument("--crop-below-mm", type=float, default=20.0, metavar="MM",
                   help="scored region: how far below the glottis along the centerline (default 20)")
    p.add_argument("--crop-above-mm", type=float, default=30.0, metavar="MM",
                   help="scored region: how far above the glottis along the centerline (default 30)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=cmd_import_ct)
