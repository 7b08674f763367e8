"""Files and folders that appear whole or not at all: the one place larynx-sim writes.

- `atomic_path(path)`: a temporary name beside `path` (same folder, so the same file
  system) to write to; on success it is renamed onto `path`, on any error removed.
  `atomic_write_bytes`, `atomic_write_text` and `atomic_write_npz` use it.
- `check_output_file(path)`: a file output (e.g. `--out T.json`) may be written: not a
  folder, not a device, its folder creatable and writable. Call it before computing.
- `staged_folder(out)`: a staging folder beside `out`; on success it replaces `out`
  whole, so an output folder holds exactly one run. `out` must be absent, empty, or an
  earlier larynx-sim output (it holds RUN_MARKER): a folder of the user's own is
  refused before anything is computed (`check_output_folder`). Staging folders left by
  a killed process (their pid is in the name) are removed by the next run.

Every refusal is an InputFileError naming the flag, so the CLI says it in one line.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
import glob
import io
import os
from pathlib import Path
import secrets
import shutil
import tempfile

import numpy as np

from larynx_sim.models.errors import InputFileError

RUN_MARKER = ".larynx-sim-output"  # in every output folder: it may be replaced whole
_MARKER_TEXT = "written by larynx-sim: this folder is replaced whole by the next run into it\n"


def mark_output_folder(folder: Path) -> None:
    """Put the RUN_MARKER into `folder` (a larynx-sim output, replaced whole by the next
    run into it) where it is not there yet."""
    if not (folder / RUN_MARKER).is_file():
        atomic_write_text(folder / RUN_MARKER, _MARKER_TEXT)
_STAGING = "staging"
_RETIRED = "retired"
OUTPUT_FOLDER_RULE = ("an earlier larynx-sim output folder there is replaced whole; "
                      "a non-empty folder of your own is refused")


def _temporary_sibling(path: Path, kind: str, suffix: str = "") -> Path:
    return path.with_name(f".{path.name}.{kind}-{os.getpid()}-{secrets.token_hex(4)}{suffix}")


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc)


def _refuse_non_file(path: Path, flag: str) -> None:
    """InputFileError if `path` exists but is no regular file (a folder, a device)."""
    if path.is_dir():
        raise InputFileError(f"{flag} '{path}' is a folder: give a file name")
    if path.exists() and not path.is_file():
        raise InputFileError(f"{flag} '{path}' exists and is not a regular file")


@contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside `path` (ending in `suffix`, default path's own, for
    writers that pick a format by it); on success the file written there is synced and
    renamed onto `path`; on any error (or if nothing was written) it is removed."""
    path = Path(path)
    _refuse_non_file(path, "output")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputFileError(f"'{path}' cannot be written ({_reason(exc)})") from None
    tmp = _temporary_sibling(path, "tmp", path.suffix if suffix is None else suffix)
    try:
        yield tmp
        if not tmp.is_file():
            raise FileNotFoundError(f"nothing was written to '{tmp}'")
        with open(tmp, "rb+") as handle:
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write `data` to `path` atomically (the file gets the usual 0o666 less umask)."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write UTF-8 `text` to `path` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_npz(path: str | os.PathLike, **arrays: np.ndarray) -> Path:
    """Write arrays as one compressed .npz at `path`, atomically."""
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    return atomic_write_bytes(path, buffer.getvalue())


def _nearest_existing(path: Path) -> Path:
    """The closest ancestor of `path` that exists (or is a link)."""
    parent = path.parent
    while not (parent.exists() or parent.is_symlink()) and parent != parent.parent:
        parent = parent.parent
    return parent


def _check_creatable_in(path: Path, given: Path, flag: str) -> None:
    """InputFileError unless `path`'s folder exists or can be made and takes new entries
    (tried with a folder that is removed at once: permissions alone miss /proc or a
    read-only mount)."""
    parent = _nearest_existing(path)
    if not parent.is_dir():
        raise InputFileError(f"{flag} '{given}' cannot be created: '{parent}' is not a folder")
    try:
        Path(tempfile.mkdtemp(prefix=".larynx-sim-probe-", dir=parent)).rmdir()
    except OSError as exc:
        raise InputFileError(f"{flag} '{given}' cannot be written: nothing can be created in '{parent}' "
                             f"({_reason(exc)})") from None


def check_output_file(path: str | os.PathLike, flag: str = "--out") -> Path:
    """`path` as a Path if one output file may be written there: absent or a regular
    file, its folder creatable and writable. InputFileError naming the flag otherwise;
    call it before the computation so a bad flag costs nothing."""
    path = Path(path)
    _refuse_non_file(path, flag)
    _check_creatable_in(Path(os.path.abspath(path)), path, flag)
    return path


def _real_target(out: Path, flag: str) -> Path:
    """The absolute path a run replaces (links resolved, so a link to an output folder
    keeps pointing at the new one); the root folder is refused."""
    target = Path(os.path.realpath(out))
    if not target.name:
        raise InputFileError(f"{flag} '{out}' is the root folder: give a folder for this run's files")
    return target


def check_output_folder(out: str | os.PathLike, flag: str = "--out") -> Path:
    """`out` as a Path if a run may write it: absent (its parent creatable), an empty
    folder, or an earlier larynx-sim output. InputFileError naming the flag otherwise;
    call it before the computation so a bad --out costs nothing."""
    out = Path(out)
    target = _real_target(out, flag)
    if out.exists() or out.is_symlink():
        if not out.is_dir():
            raise InputFileError(f"{flag} '{out}' exists and is not a folder")
        if not (out / RUN_MARKER).is_file() and any(out.iterdir()):
            raise InputFileError(f"{flag} '{out}' is a folder that larynx-sim did not write and it is not empty: "
                                 f"give a new or empty folder (an earlier output folder is replaced whole)")
    _check_creatable_in(target, out, flag)
    return out


def _remove_abandoned(target: Path) -> None:
    """Remove staging or retired siblings of `target` whose process no longer runs."""
    for sibling in target.parent.glob(f".{glob.escape(target.name)}.*-*-*"):
        kind, _, rest = sibling.name[len(target.name) + 2:].partition("-")
        pid = rest.partition("-")[0]
        if kind not in (_STAGING, _RETIRED) or not pid.isdigit():
            continue
        try:
            os.kill(int(pid), 0)
            continue  # still running
        except ProcessLookupError:
            pass
        except PermissionError:
            continue  # somebody else's live process
        shutil.rmtree(sibling, ignore_errors=True)


def _swap_in(staging: Path, target: Path, out: Path, flag: str) -> None:
    """Put `staging` where `target` is; the earlier folder goes only once it has."""
    check_output_folder(out, flag)  # a folder of the user's own may have appeared meanwhile
    retired = None
    if target.exists():
        retired = _temporary_sibling(target, _RETIRED)
        os.replace(target, retired)
    try:
        os.replace(staging, target)
    except BaseException as exc:
        if retired is not None and not target.exists():
            os.replace(retired, target)  # as it was
        if isinstance(exc, OSError):
            raise InputFileError(f"{flag} '{out}' could not be replaced ({_reason(exc)}): is another run "
                                 f"writing it?") from None
        raise
    if retired is not None:
        shutil.rmtree(retired, ignore_errors=True)


@contextmanager
def staged_folder(out: str | os.PathLike, flag: str = "--out") -> Iterator[Path]:
    """Yield a staging folder to write a run into; on success it replaces `out` whole
    (checked by `check_output_folder` first and again before the swap); on any error it
    goes and `out` is as it was."""
    out = check_output_folder(out, flag)
    target = _real_target(out, flag)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        _remove_abandoned(target)
        staging = _temporary_sibling(target, _STAGING)
        staging.mkdir()
    except OSError as exc:
        raise InputFileError(f"{flag} '{out}' cannot be written ({_reason(exc)})") from None
    try:
        mark_output_folder(staging)
        yield staging
        _swap_in(staging, target, out, flag)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
