import numpy as np
import pytest

from larynx_sim.models.files.checked_npz import load_checked_npz, save_checked_npz


@pytest.fixture
def entry(tmp_path):
    path = tmp_path / "e.npz"
    save_checked_npz(path, "source-1", a=np.arange(5.0), b=np.eye(2, dtype=np.int32))
    return path


def test_round_trip(entry):
    data = load_checked_npz(entry, "source-1")
    np.testing.assert_array_equal(data["a"], np.arange(5.0))
    assert data["b"].dtype == np.int32 and set(data) == {"a", "b"}


def test_another_source_is_discarded(entry, capsys):
    assert load_checked_npz(entry, "source-2") is None
    assert not entry.exists() and "another input" in capsys.readouterr().err


def test_an_edited_array_fails_the_checksum(entry, capsys):
    with np.load(entry) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["a"] = arrays["a"] * 2
    np.savez(entry, **arrays)
    assert load_checked_npz(entry, "source-1") is None
    assert "checksum" in capsys.readouterr().err and not entry.exists()


def test_garbage_and_missing(entry, tmp_path, capsys):
    entry.write_bytes(b"PK\x03\x04" + b"\x00" * 50)
    assert load_checked_npz(entry, "source-1") is None
    assert "cannot be read" in capsys.readouterr().err
    assert load_checked_npz(tmp_path / "none.npz", "x") is None


def test_reserved_names_are_refused(tmp_path):
    with pytest.raises(ValueError):
        save_checked_npz(tmp_path / "x.npz", "s", checksum=np.zeros(1))
