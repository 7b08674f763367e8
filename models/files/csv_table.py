"""Reading the small input tables of the bench and phantom experiments (CSV, mm/deg).

A table has a header row naming its columns; every name must be one the caller allows,
the required ones must be there, and every cell of a numeric column must be a finite
number. Blank lines are skipped; a caller may also allow comment lines (`#` first) and
empty cells in the optional columns (a trajectory's keyframe leaving a value out).
Errors name the file, the data row (1 = first row under the header), its line in the
file and the offending value, as one line.
"""

from __future__ import annotations

from collections.abc import Sequence
import csv
from dataclasses import dataclass
import math
from pathlib import Path

import numpy as np

from larynx_sim.models.errors import InputFileError, ParameterError
from larynx_sim.models.files.input_files import read_text


@dataclass(frozen=True)
class CsvTable:
    """The cells of a table as text: `columns` in file order; `rows` one dict per data
    row; `lines` each row's line number in the file; `source` the path as given."""

    source: str
    columns: tuple[str, ...]
    rows: tuple[dict[str, str], ...]
    lines: tuple[int, ...]

    def where(self, index: int) -> str:
        """`FILE: row R (line L)` for data row `index` (0-based)."""
        return f"{self.source}: row {index + 1} (line {self.lines[index]})"

    def numbers(self, column: str, limit: float | None = None, unit: str = "") -> np.ndarray:
        """A column as float64 (n,); every cell must be a finite number, of magnitude at
        most `limit` where given (`unit` for the message)."""
        out = np.empty(len(self.rows))
        for i, row in enumerate(self.rows):
            text = row[column]
            try:
                value = float(text)
            except ValueError:
                raise ParameterError(f"{self.where(i)}: {column} = {text!r} is not a number") from None
            if not math.isfinite(value):
                raise ParameterError(f"{self.where(i)}: {column} = {text!r} is not allowed: must be finite")
            if limit is not None and abs(value) > limit:
                raise ParameterError(f"{self.where(i)}: {column} = {text} is not allowed: must be within "
                                     f"+-{limit:g}{' ' + unit if unit else ''}")
            out[i] = value
        return out

    def has(self, column: str) -> bool:
        return column in self.columns


def read_csv_table(path: str | Path, required: Sequence[str], optional: Sequence[str] = (),
                   what: str = "table", comments: bool = False, blank_optional: bool = False) -> CsvTable:
    """Read a CSV file whose header holds all `required` and only allowed columns (see
    `parse_csv_table`); `what` names the file in errors, e.g. "tip poses file"."""
    text = read_text(path, what, encoding="utf-8-sig")
    return parse_csv_table(text, str(path), required, optional, what, comments, blank_optional)


def _lines(text: str, comments: bool) -> list[str]:
    """The text's lines, comment lines blanked (so that line numbers stay those of the file)."""
    lines = text.removeprefix("\ufeff").splitlines()
    if comments:
        lines = ["" if line.lstrip().startswith("#") else line for line in lines]
    return lines


def _check_header(source: str, columns: tuple[str, ...], required: Sequence[str], optional: Sequence[str]) -> None:
    allowed = tuple(required) + tuple(optional)
    unknown = [c for c in columns if c not in allowed]
    if unknown:
        raise ParameterError(f"{source}: unknown column {unknown[0]!r}; allowed: {', '.join(allowed)}")
    if len(set(columns)) != len(columns):
        raise ParameterError(f"{source}: a column appears twice in the header {', '.join(columns)}")
    missing = [c for c in required if c not in columns]
    if missing:
        raise ParameterError(f"{source}: missing column {missing[0]!r} (header has {', '.join(columns)}; "
                             f"needs {', '.join(required)})")


def parse_csv_table(text: str, source: str, required: Sequence[str], optional: Sequence[str] = (),
                    what: str = "table", comments: bool = False, blank_optional: bool = False) -> CsvTable:
    """A table from CSV text; `source` names it in errors.

    Cells are stripped of surrounding spaces; blank lines (and with `comments`, lines
    starting with `#`) are skipped, also before the header; an empty cell is an error
    (with `blank_optional`, only in a required column); a table with no data row is an
    error."""
    reader = csv.reader(_lines(text, comments))
    header = next((cells for cells in reader if any(cell.strip() for cell in cells)), None)
    if header is None:
        raise InputFileError(f"{what} {source!r} is empty: needs a header row with {', '.join(required)}")
    columns = tuple(cell.strip() for cell in header)
    _check_header(source, columns, required, optional)
    must_fill = [c for c in columns if c in required] if blank_optional else list(columns)
    rows, lines = [], []
    for cells in reader:
        if not any(cell.strip() for cell in cells):
            continue  # blank line
        line = reader.line_num
        where = f"{source}: row {len(rows) + 1} (line {line})"
        if len(cells) != len(columns):
            raise ParameterError(f"{where}: has {len(cells)} cells, the header has {len(columns)}")
        row = {c: cell.strip() for c, cell in zip(columns, cells)}
        empty = [c for c in must_fill if row[c] == ""]
        if empty:
            raise ParameterError(f"{where}: {empty[0]} is empty")
        rows.append(row)
        lines.append(line)
    if not rows:
        raise ParameterError(f"{source}: no data rows under the header")
    return CsvTable(source=source, columns=columns, rows=tuple(rows), lines=tuple(lines))
