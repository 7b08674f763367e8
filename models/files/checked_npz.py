"""Cache entries that prove their own integrity: .npz archives with a checksum.

Each entry stores its arrays, the digest of what it was computed from (`source`) and a
SHA-256 over the source digest and every array's name, dtype, shape and bytes. A file
that cannot be read (truncated, flipped bytes, not a zip), whose checksum does not
match (edited contents) or that came from another source is reported in one line on
stderr and removed, and the caller computes the entry again.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
import shutil
import sys
import zipfile
import zlib

import numpy as np

from larynx_sim.models.files.atomic_files import atomic_write_npz

_RESERVED = ("checksum", "source")


def checksum(source: str, arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 hex over `source` and the arrays (names sorted; dtype, shape, bytes)."""
    h = hashlib.sha256(source.encode())
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def save_checked_npz(path: str | Path, source: str, **arrays: np.ndarray) -> Path:
    """Write `arrays` with their checksum and `source` digest to `path`, atomically."""
    clash = set(arrays) & set(_RESERVED)
    if clash:
        raise ValueError(f"array names {sorted(clash)} are reserved")
    arrays = {k: np.asarray(v) for k, v in arrays.items()}
    return atomic_write_npz(path, checksum=np.array(checksum(source, arrays)), source=np.array(source), **arrays)


def _discard(path: Path, reason: str) -> None:
    print(f"larynx-sim: cache entry '{path}' {reason}: removed, computing it again", file=sys.stderr)
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


def load_checked_npz(path: str | Path, source: str) -> dict[str, np.ndarray] | None:
    """The arrays stored at `path` if it exists, reads whole and verifies against
    `source`; else None (a bad entry is removed with a one-line note on stderr: a file
    that fails, or anything in its place that is not a regular file, a folder too)."""
    path = Path(path)
    if not (path.exists() or path.is_symlink()):
        return None
    if not path.is_file():
        _discard(path, "is not a file")
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
        _discard(path, f"cannot be read ({type(exc).__name__})")
        return None
    stored, origin = arrays.pop("checksum", None), arrays.pop("source", None)
    if stored is None or origin is None:
        _discard(path, "has no checksum (an older format)")
        return None
    if str(origin) != source:
        _discard(path, "was computed from another input")
        return None
    if str(stored) != checksum(source, arrays):
        _discard(path, "fails its checksum (damaged or edited)")
        return None
    return arrays
