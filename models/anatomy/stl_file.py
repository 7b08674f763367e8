"""Reading STL files ourselves: binary and ASCII, with messages that say what is wrong
with the file (trimesh's reader guesses encodings through an optional dependency and
reports a bad file as a missing module or an empty mesh).

Binary: an 80-byte header, a little-endian uint32 triangle count n, then n records of
50 bytes (normal, three vertices as float32, a 2-byte attribute); the file must be
exactly 84 + 50 n bytes. ASCII: `solid [name]`, then per triangle `facet normal nx ny
nz`, `outer loop`, three `vertex x y z`, `endloop`, `endfacet`, and `endsolid [name]`;
any deviation is refused naming its line. A file that starts with `solid` but whose
size matches its binary count is binary (some exporters write `solid` into the
header). Vertices come back as float64, three per face, unmerged.
"""

from __future__ import annotations

from array import array
import io
from pathlib import Path
import struct

import numpy as np

from larynx_sim.models.errors import InputFileError

HEADER_BYTES, RECORD_BYTES = 84, 50
_RECORD = np.dtype([("normal", "<f4", (3,)), ("vertices", "<f4", (3, 3)), ("attribute", "<u2")])
_FACET = ("facet", "outer", "vertex", "vertex", "vertex", "endloop", "endfacet")


def _binary_count(data: bytes) -> int | None:
    """The triangle count of a binary STL whose size matches it exactly, else None."""
    if len(data) < HEADER_BYTES:
        return None
    count = struct.unpack("<I", data[80:84])[0]
    return count if len(data) == HEADER_BYTES + RECORD_BYTES * count else None


def read_stl(data: bytes, source: str) -> np.ndarray:
    """(n, 3, 3) float64 triangle corners, in the file's units, of the STL bytes `data`
    (`source` names it in errors); InputFileError for anything but a well-formed STL
    with at least one triangle."""
    count = _binary_count(data)
    if count is not None:
        if count == 0:
            raise InputFileError(f"mesh file '{source}' is a binary STL with 0 triangles")
        records = np.frombuffer(data, dtype=_RECORD, count=count, offset=HEADER_BYTES)
        return records["vertices"].astype(np.float64)
    if b"\0" not in data[:1024]:  # text
        if data.lstrip()[:5].lower() == b"solid":
            return _read_ascii(data, source)
        raise InputFileError(f"mesh file '{source}' is text but not an ASCII STL (no 'solid' header)")
    if len(data) < HEADER_BYTES:
        raise InputFileError(f"mesh file '{source}' is truncated: {len(data)} bytes, a binary STL needs at least "
                             f"{HEADER_BYTES}")
    promised = struct.unpack("<I", data[80:84])[0]
    expected = HEADER_BYTES + RECORD_BYTES * promised
    if len(data) < expected:
        raise InputFileError(f"mesh file '{source}' is a truncated binary STL: header promises {promised} "
                             f"triangles ({expected} bytes), the file has {len(data)} bytes")
    raise InputFileError(f"mesh file '{source}' is not a valid binary STL: its header promises {promised} "
                         f"triangles ({expected} bytes), the file has {len(data)} bytes, "
                         f"{(len(data) - HEADER_BYTES) / RECORD_BYTES:g} triangles' worth (a wrong count in the "
                         "header, or bytes after the last triangle)")


def _read_ascii(data: bytes, source: str) -> np.ndarray:
    """Streamed line by line into a flat array of doubles (a 200 MB file: about 100 MB)."""
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise InputFileError(f"mesh file '{source}' line {line}: byte 0x{data[exc.start]:02x} is not ASCII: an "
                             "ASCII STL holds only text") from None
    lines = ((number, line.split()) for number, line in enumerate(io.StringIO(text), start=1) if line.strip())
    number, words = next(lines, (0, [""]))
    if words[0].lower() != "solid":
        raise InputFileError(f"mesh file '{source}' is text but not an ASCII STL (no 'solid' header)")
    corners, step = array("d"), 0
    for number, words in lines:
        expected = _FACET[step]
        keyword = words[0].lower()
        if step == 0 and keyword == "endsolid":
            break
        if keyword != expected:
            raise InputFileError(f"mesh file '{source}' line {number}: expected '{expected}', found "
                                 f"{' '.join(words)[:60]!r}: not a valid ASCII STL")
        if expected == "vertex":
            corners.extend(_three_numbers(words, source, number))
        step = (step + 1) % len(_FACET)
    else:
        where = "inside a facet" if step else "without an 'endsolid' line"
        raise InputFileError(f"mesh file '{source}' ends {where}: the ASCII STL is truncated")
    if not corners:
        raise InputFileError(f"mesh file '{source}' is an ASCII STL with 0 triangles")
    return np.frombuffer(corners, dtype=np.float64).reshape(-1, 3, 3).copy()


def _three_numbers(words: list[str], source: str, number: int) -> list[float]:
    try:
        values = [float(w) for w in words[1:]]
    except ValueError:
        values = []
    if len(values) != 3:
        raise InputFileError(f"mesh file '{source}' line {number}: {' '.join(words)[:60]!r} is not 'vertex x y z' "
                             "with three numbers")
    return values


def stl_mesh(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (3n, 3), faces (n, 3)) of triangle corners (n, 3, 3), one vertex per corner."""
    return corners.reshape(-1, 3), np.arange(3 * len(corners), dtype=np.int64).reshape(-1, 3)


def read_stl_file(path: str | Path, limit: int) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, faces) of the STL file at `path`, at most `limit` bytes."""
    from larynx_sim.models.files.input_files import read_bytes

    return stl_mesh(read_stl(read_bytes(path, "mesh file", limit), str(path)))
