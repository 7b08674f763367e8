"""The input-table reader: columns checked, cells as numbers, errors name row and line."""

import numpy as np
import pytest

from larynx_sim.models.errors import InputFileError, ParameterError
from larynx_sim.models.files.csv_table import parse_csv_table, read_csv_table


def _table(tmp_path, text, required=("a", "b"), optional=("c",)):
    path = tmp_path / "t.csv"
    path.write_text(text, encoding="utf-8")
    return read_csv_table(path, required, optional)


def test_reads_numbers_skipping_blank_lines_and_spaces(tmp_path):
    table = _table(tmp_path, "\ufeff a , b\n1, 2.5\n\n 3 ,-4e-1\n")
    assert table.columns == ("a", "b") and table.lines == (2, 4)
    assert np.array_equal(table.numbers("b"), [2.5, -0.4])
    assert table.where(1).endswith("row 2 (line 4)") and not table.has("c")


@pytest.mark.parametrize("text, match", [
    ("a\n1\n", "missing column 'b'"),
    ("a,b,d\n1,2,3\n", "unknown column 'd'"),
    ("a,b,a\n1,2,3\n", "unknown column|twice"),
    ("a,b\n1\n", "row 1 (line 2): has 1 cells"),
    ("a,b\n1,\n", "row 1 (line 2): b is empty"),
    ("a,b\n", "no data rows"),
])
def test_malformed_tables_are_refused(tmp_path, text, match):
    with pytest.raises(ParameterError) as exc:
        _table(tmp_path, text)
    assert any(part in str(exc.value) for part in match.split("|"))


@pytest.mark.parametrize("cell, match", [("x", "is not a number"), ("inf", "is not allowed: must be finite")])
def test_bad_cells_name_the_value(tmp_path, cell, match):
    table = _table(tmp_path, f"a,b\n1,2\n3,{cell}\n")
    with pytest.raises(ParameterError) as exc:
        table.numbers("b")
    assert f"t.csv: row 2 (line 3): b = '{cell}' {match}" in str(exc.value)


def test_missing_and_empty_files(tmp_path):
    with pytest.raises(InputFileError, match="does not exist"):
        read_csv_table(tmp_path / "none.csv", ("a",))
    with pytest.raises(InputFileError, match="is empty"):
        _table(tmp_path, "")


def test_blank_lines_before_the_header_are_skipped(tmp_path):
    table = _table(tmp_path, "\n  \na,b\n1,2\n")
    assert table.columns == ("a", "b") and table.lines == (4,)


def test_comment_lines_keep_the_file_line_numbers():
    text = "\ufeff# made by hand\na,b\n# first\n1,2\n  # second, \"quoted\n3,4\n"
    table = parse_csv_table(text, "c.csv", ("a", "b"), comments=True)
    assert table.lines == (4, 6) and table.numbers("a").tolist() == [1.0, 3.0]
    with pytest.raises(ParameterError, match="unknown column '# first'"):
        parse_csv_table("# first\na,b\n1,2\n", "c.csv", ("a", "b"))  # without comments: a header


def test_blank_optional_cells_are_allowed_only_where_asked():
    text = "a,c\n1,\n2,5\n"
    table = parse_csv_table(text, "o.csv", ("a",), ("c",), blank_optional=True)
    assert table.rows[0]["c"] == "" and table.rows[1]["c"] == "5"
    with pytest.raises(ParameterError, match=r"^o.csv: row 1 \(line 2\): c is empty$"):
        parse_csv_table(text, "o.csv", ("a",), ("c",))
    with pytest.raises(ParameterError, match=r"^o.csv: row 1 \(line 2\): a is empty$"):
        parse_csv_table("a,c\n,1\n", "o.csv", ("a",), ("c",), blank_optional=True)
