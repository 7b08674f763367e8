"""A sweep's output folder belongs to one study, and one sweep at a time (issue 24).

- `study_record(study)`: the study's name, file and hash (SHA-256 of what it asks for:
  its designs, anatomies, fibers, protocol, configurations, rays, seeds and targets,
  not where its file lies or how it is formatted). A sweep writes it to DIR/STUDY_FILE
  before its first job and into the finished folder.
- `sweep_lock(out)`: an exclusive lock on a file beside DIR (`.DIR.sweep-lock`, so that
  the final swap of DIR leaves it alone), held for the whole sweep and removed at its
  end; a second sweep into the same folder is refused in one line. The kernel drops the
  lock when the process ends, however it ends, so a file a killed sweep leaves is no
  lock (the next sweep takes it).
- `claim_folder(out, ...)`: whether this study's jobs may go into DIR. An absent or
  empty DIR is this sweep's own; DIR holding this study (same hash) is resumed
  (`resume`) or computed again; DIR holding another study, or another larynx-sim
  output, is refused naming both, unless `force`, which replaces it whole before the
  first job. A folder of an earlier larynx-sim without a record is this study's when
  every job stored in it is one of this study's jobs. So a folder never mixes the jobs
  of two studies, and a finished study is never lost without --force.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import asdict, dataclass
import errno
import fcntl
import hashlib
import json
import os
from pathlib import Path
import time

from larynx_sim.analysis.coverage_map import JOBS
from larynx_sim.models.errors import LarynxSimError, ParameterError
from larynx_sim.models.files.atomic_files import atomic_write_text, mark_output_folder, staged_folder
from larynx_sim.models.files.input_files import TEXT_LIMIT, read_text

STUDY_FILE = "study.json"
LOCK_KIND = "sweep-lock"


@dataclass(frozen=True)
class StudyRecord:
    """Which study a folder holds: its name, its file and its hash (hex)."""

    name: str
    source: str
    hash: str

    def __str__(self) -> str:
        return f"study {self.name!r} ({self.source}, hash {self.hash[:12]})"


def study_content(study) -> dict:
    """What a study asks for, in file units: the part its hash covers."""
    return {"name": study.name, "designs": [{"label": p.label, "design": p.design.to_toml_tables()}
                                            for p in study.designs],
            "anatomies": [str(a) for a in study.anatomies], "fibers": list(study.fibers),
            "protocol": study.protocol, "configs": study.configs, "rays": study.rays,
            "seeds": [int(s) for s in study.seeds], "target_regions": list(study.target_regions or ())}


def study_record(study) -> StudyRecord:
    """The record of `study` (see the module doc)."""
    text = json.dumps(study_content(study), sort_keys=True, separators=(",", ":"))
    return StudyRecord(str(study.name), str(study.source), hashlib.sha256(text.encode("utf-8")).hexdigest())


def read_study_record(out: Path) -> StudyRecord | None:
    """The record in DIR, None where there is none; a damaged one reads as another study's."""
    path = out / STUDY_FILE
    if not path.exists():
        return None
    try:
        entry = json.loads(read_text(path, "study record", limit=TEXT_LIMIT))
        return StudyRecord(str(entry["name"]), str(entry["source"]), str(entry["hash"]))
    except (LarynxSimError, ValueError, KeyError, TypeError):
        return StudyRecord("?", str(path), "damaged record")


def write_study_record(folder: Path, record: StudyRecord) -> None:
    atomic_write_text(folder / STUDY_FILE, json.dumps(asdict(record), indent=2) + "\n")


def _lock_path(out: Path) -> Path:
    target = Path(os.path.realpath(out))
    return target.with_name(f".{target.name}.{LOCK_KIND}")


@contextmanager
def sweep_lock(out: Path):
    """Hold the folder's sweep lock (module doc); ParameterError where another sweep holds it."""
    path = _lock_path(out)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handle = open(path, "a+", encoding="utf-8")
    except OSError as exc:
        raise ParameterError(f"--out '{out}' cannot be locked ({exc.strerror or exc})") from None
    with handle:
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EAGAIN, errno.EACCES):
                raise ParameterError(f"--out '{out}' cannot be locked ({exc.strerror or exc})") from None
            handle.seek(0)
            holder = " ".join(handle.read(200).split()) or "another process"
            raise ParameterError(f"--out '{out}' is in use by another sweep ({holder}): wait for it to end, or "
                                 "give another --out") from None
        if _inode(path) != os.fstat(handle.fileno()).st_ino:  # the holder before us removed it meanwhile
            raise ParameterError(f"--out '{out}' is in use by another sweep (it just ended or started): try "
                                 "again") from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"pid {os.getpid()} since {time.strftime('%Y-%m-%d %H:%M:%S')}\n")
        handle.flush()
        try:
            yield
        finally:
            path.unlink(missing_ok=True)  # still held: whoever opened it before checks its inode, as above
            fcntl.flock(handle.fileno(), fcntl.LOCK_UN)


def _inode(path: Path) -> int | None:
    try:
        return os.stat(path).st_ino
    except OSError:
        return None


def _holds_anything(out: Path) -> bool:
    return out.is_dir() and any(out.iterdir())


def _stored_keys(out: Path) -> set[str]:
    jobs = out / JOBS
    return {p.stem for p in jobs.glob("*.json")} if jobs.is_dir() else set()


def claim_folder(out: Path, study, keys: set[str], resume: bool, force: bool) -> bool:
    """Check that this study's jobs may go into `out` (module doc); True where DIR is new
    or empty (the sweep then removes it again if it stores no job). `keys`: this study's
    job keys. ParameterError (one line, naming both studies) where it may not."""
    mine = study_record(study)
    if not _holds_anything(out):
        if resume:
            raise ParameterError(f"--resume: '{out}' holds no {JOBS}/ folder: it is not an earlier sweep output "
                                 "(leave out --resume to start one)")
        return True
    theirs = read_study_record(out)
    if theirs is not None and theirs.hash == mine.hash:
        return False
    if theirs is None and resume:
        stored = _stored_keys(out)
        if stored and stored <= keys:  # an earlier larynx-sim's sweep of this very study
            return False
    if force:
        return False
    held = str(theirs) if theirs is not None else "another larynx-sim output (no study recorded in it)"
    raise ParameterError(f"{'--resume: ' if resume else ''}--out '{out}' holds {held}, not {mine}: its finished "
                         "jobs would be lost or mixed; give the same study, a new --out, or --force to replace it")


def prepare_folder(out: Path, study, force: bool) -> Path:
    """DIR ready for this study's jobs: replaced whole by an empty folder first where
    `force` and it holds another study; marked, with its study record; returns DIR/jobs."""
    record = study_record(study)
    try:
        theirs = read_study_record(out)
        if force and _holds_anything(out) and (theirs is None or theirs.hash != record.hash):
            with staged_folder(out) as staging:  # the other study goes whole, at once
                write_study_record(staging, record)
        jobs = out / JOBS
        jobs.mkdir(parents=True, exist_ok=True)
        mark_output_folder(out)
        write_study_record(out, record)
    except OSError as exc:
        raise ParameterError(f"--out '{out}' cannot be written ({exc.strerror or exc})") from None
    return jobs
