import pytest

from larynx_sim.models.errors import InputFileError
from larynx_sim.models.files.input_files import parse_toml, read_text


def test_read_text_names_the_file_and_what_it_is(tmp_path):
    good = tmp_path / "a.toml"
    good.write_text("x = 1\n", encoding="utf-8")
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


def test_a_file_over_its_limit_is_refused_from_its_size_and_an_endless_one_at_the_limit(tmp_path):
    from larynx_sim.models.files.input_files import read_bytes

    big = tmp_path / "big.csv"
    big.write_bytes(b"x" * 101)
    assert read_bytes(big, "table", limit=101) == b"x" * 101
    with pytest.raises(InputFileError, match=r"table '.*big.csv' is 0.0 MB: larger than the 0.0001 MB allowed"):
        read_bytes(big, "table", limit=100)
    with pytest.raises(InputFileError, match=r"'/dev/zero' is larger than the 0.001 MB allowed for it \(not a regular"):
        read_bytes("/dev/zero", "design file", limit=1000)


def test_deeply_nested_toml_is_refused_in_one_line():
    with pytest.raises(InputFileError, match="not valid TOML"):
        parse_toml("a = " + "[" * 100_000, "deep.toml")
