"""Files and output folders appear whole or not at all; an output folder holds one run;
a bad output path is refused before anything is written."""

import os
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from larynx_sim.models.errors import InputFileError
from larynx_sim.models.files.atomic_files import (
    RUN_MARKER,
    atomic_path,
    atomic_write_bytes,
    atomic_write_npz,
    atomic_write_text,
    check_output_file,
    check_output_folder,
    staged_folder,
)


def _names(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


# --- single files ---------------------------------------------------------------------

def test_atomic_write_replaces_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "sub" / "a.txt"
    assert atomic_write_text(target, "first é") == target
    atomic_write_bytes(target, b"second")
    assert target.read_bytes() == b"second"
    assert _names(target.parent) == ["a.txt"]


def test_failed_write_keeps_the_old_file(tmp_path):
    target = tmp_path / "a.bin"
    target.write_bytes(b"old")
    with pytest.raises(TypeError):
        atomic_write_bytes(target, "not bytes")  # type: ignore[arg-type]
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("half way")
    assert target.read_bytes() == b"old" and _names(tmp_path) == ["a.bin"]


def test_atomic_path_keeps_the_suffix_and_refuses_writing_nothing(tmp_path):
    target = tmp_path / "movie.mp4"
    with atomic_path(target) as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".mp4" and not tmp.exists()
        tmp.write_bytes(b"x")
    with pytest.raises(FileNotFoundError), atomic_path(tmp_path / "never.bin"):
        pass
    assert _names(tmp_path) == ["movie.mp4"]


def test_atomic_write_npz_round_trips(tmp_path):
    a = np.arange(6.0).reshape(2, 3)
    atomic_write_npz(tmp_path / "h.npz", a=a)
    with np.load(tmp_path / "h.npz") as data:
        np.testing.assert_array_equal(data["a"], a)


def test_a_folder_is_never_replaced_by_a_file(tmp_path):
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "keep").write_text("x", encoding="utf-8")
    with pytest.raises(InputFileError, match="is a folder"):
        atomic_write_text(tmp_path / "d", "y")
    assert _names(tmp_path / "d") == ["keep"]


@pytest.mark.parametrize("case, match", [
    ("folder", "is a folder: give a file name"),
    ("under_a_file", "cannot be created: .*FILE' is not a folder"),
    ("device", "is not a regular file"),
])
def test_check_output_file_refuses(tmp_path, case, match):
    (tmp_path / "FILE").write_text("x", encoding="utf-8")
    path = {"folder": tmp_path, "under_a_file": tmp_path / "FILE" / "sub" / "T.json",
            "device": Path(os.devnull)}[case]
    with pytest.raises(InputFileError, match=match) as exc:
        check_output_file(path, "--still")
    assert str(exc.value).startswith("--still ")


def test_check_output_file_accepts_new_and_existing_files(tmp_path):
    (tmp_path / "old.json").write_text("{}", encoding="utf-8")
    assert check_output_file(tmp_path / "old.json") == tmp_path / "old.json"
    assert check_output_file(tmp_path / "new" / "deeper" / "T.json") == tmp_path / "new" / "deeper" / "T.json"
    assert _names(tmp_path) == ["old.json"]  # the check creates nothing


@pytest.mark.skipif(not Path("/proc/self").exists(), reason="needs Linux /proc")
def test_unwritable_places_are_found_by_trying_not_by_permissions():
    for check in (check_output_file, check_output_folder):
        with pytest.raises(InputFileError, match="nothing can be created in '/proc'"):
            check("/proc/larynx-sim-x")


# --- output folders -------------------------------------------------------------------

def test_check_output_folder_accepts_new_empty_and_earlier_output(tmp_path):
    assert check_output_folder(tmp_path / "a" / "b") == tmp_path / "a" / "b"
    (tmp_path / "empty").mkdir()
    check_output_folder(tmp_path / "empty")
    (tmp_path / "earlier").mkdir()
    (tmp_path / "earlier" / RUN_MARKER).write_text("", encoding="utf-8")
    (tmp_path / "earlier" / "coverage.json").write_text("{}", encoding="utf-8")
    check_output_folder(tmp_path / "earlier")
    assert _names(tmp_path) == ["earlier", "empty"]


@pytest.mark.parametrize("case, match", [
    ("own", "larynx-sim did not write and it is not empty"),
    ("file", "exists and is not a folder"),
    ("under_a_file", "cannot be created: .*FILE' is not a folder"),
    ("dangling_link", "exists and is not a folder"),
    ("root", "is the root folder"),
])
def test_check_output_folder_refuses(tmp_path, case, match):
    (tmp_path / "FILE").write_text("x", encoding="utf-8")
    (tmp_path / "own").mkdir()
    (tmp_path / "own" / "thesis.tex").write_text("mine", encoding="utf-8")
    (tmp_path / "link").symlink_to(tmp_path / "nowhere")
    out = {"own": tmp_path / "own", "file": tmp_path / "FILE", "under_a_file": tmp_path / "FILE" / "sub",
           "dangling_link": tmp_path / "link", "root": Path("/")}[case]
    with pytest.raises(InputFileError, match=match):
        check_output_folder(out, "--out")
    assert (tmp_path / "own" / "thesis.tex").read_text(encoding="utf-8") == "mine"


def test_files_arrive_together_with_the_marker(tmp_path):
    out = tmp_path / "deep" / "run"
    with staged_folder(out) as staging:
        (staging / "a.txt").write_text("a", encoding="utf-8")
        assert not out.exists() and staging.parent == out.parent
    assert _names(out) == sorted([RUN_MARKER, "a.txt"])
    assert _names(out.parent) == ["run"]


def test_a_second_run_replaces_the_first_whole(tmp_path):
    out = tmp_path / "run"
    with staged_folder(out) as staging:
        (staging / "first.png").write_text("1", encoding="utf-8")
        (staging / "common.json").write_text("1", encoding="utf-8")
    with staged_folder(out) as staging:
        (staging / "common.json").write_text("2", encoding="utf-8")
    assert _names(out) == sorted([RUN_MARKER, "common.json"])
    assert (out / "common.json").read_text(encoding="utf-8") == "2"
    assert _names(tmp_path) == ["run"]


def test_an_error_leaves_the_earlier_run_as_it_was(tmp_path):
    out = tmp_path / "run"
    with staged_folder(out) as staging:
        (staging / "a.txt").write_text("a", encoding="utf-8")
    with pytest.raises(RuntimeError), staged_folder(out) as staging:
        (staging / "b.txt").write_text("b", encoding="utf-8")
        raise RuntimeError("half way")
    assert _names(out) == sorted([RUN_MARKER, "a.txt"]) and _names(tmp_path) == ["run"]
    with pytest.raises(RuntimeError), staged_folder(tmp_path / "new"):
        raise RuntimeError("nothing yet")
    assert _names(tmp_path) == ["run"]


def test_a_folder_of_the_users_that_appears_during_the_run_is_kept(tmp_path):
    out = tmp_path / "run"
    with pytest.raises(InputFileError, match="did not write"), staged_folder(out) as staging:
        (staging / "a.txt").write_text("a", encoding="utf-8")
        out.mkdir()
        (out / "mine.txt").write_text("mine", encoding="utf-8")
    assert _names(out) == ["mine.txt"] and _names(tmp_path) == ["run"]


def test_a_link_to_an_output_folder_keeps_pointing_at_the_new_run(tmp_path):
    real = tmp_path / "real"
    with staged_folder(real) as staging:
        (staging / "old.txt").write_text("old", encoding="utf-8")
    (tmp_path / "link").symlink_to(real)
    with staged_folder(tmp_path / "link") as staging:
        (staging / "new.txt").write_text("new", encoding="utf-8")
    assert (tmp_path / "link").is_symlink()
    assert _names(real) == sorted([RUN_MARKER, "new.txt"])


def test_abandoned_staging_of_a_dead_process_goes_a_live_ones_stays(tmp_path):
    out = tmp_path / "run"
    dead = tmp_path / f".run.staging-{_dead_pid()}-0123abcd"
    live = tmp_path / f".run.retired-{os.getpid()}-0123abcd"
    other = tmp_path / f".run.notes-{_dead_pid()}-0123abcd"
    for folder in (dead, live, other):
        folder.mkdir()
        (folder / "x").write_text("x", encoding="utf-8")
    with staged_folder(out) as staging:
        (staging / "a.txt").write_text("a", encoding="utf-8")
    assert not dead.exists() and live.exists() and other.exists()
