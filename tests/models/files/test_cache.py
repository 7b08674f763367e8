"""cache_dir location rules (atomic writes: tests/models/files/test_atomic_files.py)."""

import pytest

from larynx_sim.models.errors import InputFileError
from larynx_sim.models.files.cache import cache_dir


def test_explicit_variable_wins(tmp_path, monkeypatch):
    monkeypatch.setenv("LARYNX_SIM_CACHE", str(tmp_path / "mine" / "deep"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    path = cache_dir()
    assert path == tmp_path / "mine" / "deep"
    assert path.is_dir()
    assert not (tmp_path / "xdg").exists()


def test_xdg_cache_home_when_no_explicit_variable(tmp_path, monkeypatch):
    monkeypatch.delenv("LARYNX_SIM_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "xdg" / "larynx-sim"
    assert (tmp_path / "xdg" / "larynx-sim").is_dir()


def test_empty_variables_fall_back_to_home(tmp_path, monkeypatch):
    monkeypatch.setenv("LARYNX_SIM_CACHE", "")
    monkeypatch.setenv("XDG_CACHE_HOME", "")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache_dir() == tmp_path / "home" / ".cache" / "larynx-sim"
    assert cache_dir().is_dir()


def test_cache_path_that_is_a_file_is_refused(tmp_path, monkeypatch):
    (tmp_path / "taken").write_text("x", encoding="utf-8")
    monkeypatch.setenv("LARYNX_SIM_CACHE", str(tmp_path / "taken" / "sub"))
    with pytest.raises(InputFileError, match=r"cache folder '.*taken/sub' cannot be created .*"
                                             r"set LARYNX_SIM_CACHE to a writable folder"):
        cache_dir()
