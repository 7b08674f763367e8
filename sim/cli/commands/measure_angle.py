"""`larynx-sim measure-angle`: the bending angle of the sheath in side-on photos."""

from __future__ import annotations

import argparse
import math

import numpy as np

from larynx_sim.models.errors import InputFileError, ParameterError
from larynx_sim.models.files.input_files import IMAGE_LIMIT, PIXEL_LIMIT, check_input_file, read_bytes
from larynx_sim.sim.cli.options import print_json


def _read_image(path: str):
    """(h, w, 3) or (h, w) uint8 of the photo at `path`: at most IMAGE_LIMIT bytes, and its
    size, read from the header before anything is decoded, at most PIXEL_LIMIT pixels (a
    decompression bomb is refused unopened). Decoded by PIL, whose PNG reader says a fault
    as an exception, where OpenCV's libpng printed its own warnings on stderr."""
    import io

    from PIL import Image, UnidentifiedImageError

    data = read_bytes(path, "image", IMAGE_LIMIT)
    pil_limit, Image.MAX_IMAGE_PIXELS = Image.MAX_IMAGE_PIXELS, None  # PIL's own bomb check: ours is below
    try:
        with Image.open(io.BytesIO(data)) as image:  # reads the header only
            width, height = image.size
            if width * height > PIXEL_LIMIT:
                raise ParameterError(f"image {path!r} is {width} x {height} px = {width * height / 1e6:.3g} "
                                     f"megapixels: at most {PIXEL_LIMIT / 1e6:g} megapixels are allowed")
            if image.mode.startswith("I;16") or image.mode in ("I", "F"):  # 16-bit or float grey: to 8 bits
                grey = np.asarray(image, dtype=np.float64)
                top = grey.max()
                return (grey * (255.0 / top) if top > 0 else grey).astype(np.uint8)
            return np.asarray(image.convert("RGB"))
    except ParameterError:
        raise
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError, EOFError) as exc:
        raise InputFileError(f"image {path!r} cannot be read as an image (PNG, JPEG, TIFF, BMP, ...): "
                             f"{' '.join(str(exc).split())[:120]}") from None
    finally:
        Image.MAX_IMAGE_PIXELS = pil_limit


def cmd_measure_angle(args: argparse.Namespace) -> int:
    from larynx_sim.analysis.bend_angle import measure_bend_angle
    from larynx_sim.analysis.tables import format_table
    from larynx_sim.models.files.provenance import versions

    if args.mm_per_px is not None and not (math.isfinite(args.mm_per_px) and args.mm_per_px > 0.0):
        raise ParameterError(f"--mm-per-px {args.mm_per_px:g} is not allowed: must be > 0")
    if args.fit_length_mm is not None and args.mm_per_px is None:
        raise ParameterError("--fit-length-mm needs --mm-per-px (the photos' scale)")
    for path in args.images:  # a missing file, a folder or one too large fails before any work
        check_input_file(path, "image", IMAGE_LIMIT)
    measurements = []
    for path in args.images:
        try:
            measurements.append(measure_bend_angle(_read_image(path), args.mm_per_px, args.fit_length_mm))
        except ParameterError as exc:
            raise ParameterError(f"{path}: {exc}") from None
    if args.json:
        document = {"images": list(args.images), "angles_deg": [m.angle_deg for m in measurements]}
        if args.mm_per_px is not None:
            document["mm_per_px"] = args.mm_per_px
        document["details"] = [m.as_dict() for m in measurements]
        document["versions"] = versions()
        print_json(document)
        return 0
    headers = ["image", "angle_deg", "signed_deg", "diameter_px"]
    if args.mm_per_px is not None:
        headers += ["diameter_mm", "length_mm", "fit_length_mm"]
    rows = []
    for path, m in zip(args.images, measurements):
        row = [path, f"{m.angle_deg:.2f}", f"{m.signed_angle_deg:+.2f}", f"{m.diameter_px:.1f}"]
        if args.mm_per_px is not None:
            d = m.as_dict()
            row += [f"{d['diameter_mm']:.3f}", f"{d['length_mm']:.2f}", f"{d['fit_length_mm']:.3f}"]
        rows.append(row)
    print(format_table(headers, rows))
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "measure-angle", help="bending angle of the sheath in side-on photos",
        description="Segment the sheath from its plain background (dark or bright), find its centreline and "
                    "fit lines to the straight base and the straight tip; the angle between them, unsigned, "
                    "in deg (0 straight, ~107 with every notch closed). The straight base should run out "
                    "through an image edge, or be the lower end.")
    p.add_argument("images", nargs="+", metavar="IMAGE", help="photo(s): PNG, JPEG, TIFF, ...")
    p.add_argument("--mm-per-px", type=float, metavar="V",
                   help="the photos' scale [mm/px]: adds the sheath's diameter, centreline length and fitted "
                        "portion length in mm (a check on the scale: the prototype is 1.1 mm wide) and allows "
                        "--fit-length-mm")
    p.add_argument("--fit-length-mm", type=float, metavar="L",
                   help="length of each fitted end portion [mm] (default 1.5 sheath diameters; keep it within "
                        "the straight tip: about 2.4 mm on the prototype)")
    p.add_argument("--json", action="store_true",
                   help="print {\"images\": [...], \"angles_deg\": [...], \"details\": [...]} in the order given")
    p.set_defaults(handler=cmd_measure_angle)
