"""Reading the user's input files: one place for the size limits and for the messages a
missing, unreadable, oversized or malformed file gets (always an InputFileError naming
the file).

Every input file is bounded before it is read (issue 24): a regular file larger than
its limit is refused from its size alone, and anything else (a pipe, /dev/zero, a file
that grows) is read to at most its limit plus one byte, so no input file can take more
memory than its limit. The limits, in bytes:

- TEXT_LIMIT: the hand-written tables and settings, TOML, CSV and JSON (design,
  study, calibration, anatomy.toml, trajectories, tip poses, fiducials, face
  selections, registrations): 8 MB, a hundred times the largest one we know of (a
  100,000-keyframe trajectory is about 6 MB);
- RESULT_LIMIT: larynx-sim's own results read back (coverage.json, sweep.json, a
  sweep's job records): 256 MB;
- MESH_LIMIT: mesh files (STL, OBJ, PLY; models.anatomy.mesh_io holds the face
  limit): 200 MB, a binary STL of 4 million faces (the shared scans are 0.4-4 MB);
- IMAGE_LIMIT: photos (measure-angle): 200 MB, and PIXEL_LIMIT pixels at most, read
  from the image's header before it is decoded (a decompression bomb is a few KB).
"""

from __future__ import annotations

from pathlib import Path
import stat
import tomllib

from larynx_sim.models.errors import InputFileError

MB = 1_000_000
TEXT_LIMIT = 8 * MB
RESULT_LIMIT = 256 * MB
MESH_LIMIT = 200 * MB
IMAGE_LIMIT = 200 * MB
PIXEL_LIMIT = 100_000_000  # 100 megapixels: a 10,000 x 10,000 photo, 300 MB decoded as RGB


def _size_text(limit: int) -> str:
    return f"{limit / MB:g} MB"


def check_input_file(path: str | Path, what: str, limit: int) -> Path:
    """`path` as a Path if it names something readable that is not a folder and, when it
    is a regular file, not larger than `limit` bytes; InputFileError otherwise."""
    path = Path(path)
    try:
        info = path.stat()
    except FileNotFoundError:
        raise InputFileError(f"{what} {str(path)!r} does not exist") from None
    except OSError as exc:
        raise InputFileError(f"{what} {str(path)!r} cannot be read ({exc.strerror or exc})") from None
    if stat.S_ISDIR(info.st_mode):
        raise InputFileError(f"{what} {str(path)!r} is a folder: give a file")
    if stat.S_ISREG(info.st_mode) and info.st_size > limit:
        raise InputFileError(f"{what} {str(path)!r} is {info.st_size / MB:.1f} MB: larger than the "
                             f"{_size_text(limit)} allowed for it")
    return path


def read_bytes(path: str | Path, what: str, limit: int = TEXT_LIMIT) -> bytes:
    """The bytes of `path`, at most `limit` of them (more is refused: see the module doc);
    `what` names it in errors, e.g. "design file"."""
    path = check_input_file(path, what, limit)
    try:
        with open(path, "rb") as handle:
            data = handle.read(limit + 1)
    except OSError as exc:
        raise InputFileError(f"{what} {str(path)!r} cannot be read ({exc.strerror or exc})") from None
    if len(data) > limit:
        raise InputFileError(f"{what} {str(path)!r} is larger than the {_size_text(limit)} allowed for it "
                             "(not a regular file, or still growing)")
    return data


def read_text(path: str | Path, what: str, encoding: str = "utf-8", limit: int = TEXT_LIMIT) -> str:
    """The text of `path`, at most `limit` bytes of it; `what` names it in errors."""
    data = read_bytes(path, what, limit)
    try:
        return data.decode(encoding)
    except UnicodeDecodeError as exc:
        raise InputFileError(f"{what} {str(path)!r} cannot be read ({exc})") from None


def parse_toml(text: str, source: str) -> dict:
    """TOML text as a dict; `source` names it in errors."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputFileError(f"{source}: not valid TOML ({exc})") from None
    except RecursionError:  # thousands of nested arrays
        raise InputFileError(f"{source}: not valid TOML (nested too deeply)") from None
