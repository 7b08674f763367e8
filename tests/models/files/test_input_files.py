import pytest

from larynx_sim.models.errors import InputFileError
from larynx_sim.models.files.input_files import parse_toml, read_text


def test_read_text_names_the_file_and_what_it_is(tmp_path):
    good = tmp_path / "a.toml"
    good.write_text("x = 1\n")
    assert read_text(good, "design file") == "x = 1\n"
    with pytest.raises(InputFileError, match=r"design file '.*missing.toml' does not exist"):
        read_text(tmp_path / "missing.toml", "design file")
    binary = tmp_path / "b.toml"
    binary.write_bytes(b"\xff\xfe\x00bad")
    with pytest.raises(InputFileError, match=r"calibration file '.*b.toml' cannot be read"):
        read_text(binary, "calibration file")
    with pytest.raises(InputFileError, match="is a folder: give a file"):
        read_text(tmp_path, "trajectory file")


def test_parse_toml_refuses_bad_syntax_with_the_source():
    assert parse_toml("a = 2\n[b]\nc = 'x'\n", "f.toml") == {"a": 2, "b": {"c": "x"}}
    with pytest.raises(InputFileError, match=r"f.toml: not valid TOML"):
        parse_toml("a = = 2", "f.toml")
