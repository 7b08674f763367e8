"""The reference tables of the design file and the study file (docs/reference/) list
exactly the keys their parsers accept. The parsers are asked, not copied: each refuses an
unknown key with the list of the keys it allows, and that list is compared with the
table. A key added to a parser but not to its table fails here, and so does a key in a
table that the parser refuses."""

import re

import pytest

from larynx_sim.models.errors import ParameterError
from larynx_sim.models.sheath.design import Design, design_from_toml
from larynx_sim.models.study import TABLES, design_keys, study_from_toml
from tests.docs.markdown import code_name, tables
from tests.paths import ROOT

REFERENCE = ROOT / "docs" / "reference"
DESIGN_KEY = "<design key>"  # the study table's stand-in for every key of the design file


def documented(page: str) -> dict[str, list[str]]:
    """The one table of keys of a reference page: key -> its row's cells."""
    path = REFERENCE / page
    keyed = [table for table in tables(path.read_text(encoding="utf-8")) if table and table[0][0] == "key"]
    assert len(keyed) == 1, f"{path}: expected one table of keys (first column 'key'), found {len(keyed)}"
    rows = keyed[0][1:]
    keys = [code_name(row[0]) for row in rows]
    assert None not in keys, f"{path}: every key cell is one code span: {[r[0] for r in rows]}"
    assert len(set(keys)) == len(keys), f"{path}: a key is listed twice"
    return dict(zip(keys, rows))


def allowed(refusal: str, source: str = "") -> list[str]:
    """The parser's list of allowed names from its refusal of an unknown one."""
    match = re.search(r"allowed: (.*?)(?: \(|$)", refusal)
    assert match, f"no list of allowed keys in {refusal!r} ({source})"
    return [name.strip().strip("[]") for name in match.group(1).split(",")]


def refusal(parse, text: str) -> str:
    with pytest.raises(ParameterError) as error:
        parse(text)
    return str(error.value)


def design_parser_keys() -> set[str]:
    """Every "table.key" the design-file parser accepts: its tables, and each table's keys."""
    names = allowed(refusal(design_from_toml, "[no_such_table]\n"))
    keys = set()
    for table in names:
        keys |= {f"{table}.{key}" for key in allowed(refusal(design_from_toml, f"[{table}]\nno_such_key = 1\n"))}
    return keys


def test_the_design_table_lists_exactly_the_keys_the_design_parser_accepts():
    accepted = design_parser_keys()
    listed = set(documented("design-file.md"))
    assert listed - accepted == set(), "documented in docs/reference/design-file.md but refused by the parser"
    assert accepted - listed == set(), "accepted by models.sheath.design but missing from docs/reference/design-file.md"
    assert set(design_keys()) == accepted  # the study's design keys are the same ones


def test_the_design_table_gives_each_keys_default():
    """The `default` column is the parser's: a file of those values is the default design."""
    rows = documented("design-file.md")
    tables_ = {}
    for key, row in rows.items():
        if row[1] != "-":  # a key whose default is to be left out
            table, name = key.split(".", 1)
            tables_.setdefault(table, []).append(f"{name} = {row[1]}")
    text = "".join(f"[{table}]\n" + "\n".join(lines) + "\n" for table, lines in tables_.items())
    assert design_from_toml(text) == Design()
    defaults = {f"{table}.{name}" for table, values in Design().to_toml_tables().items() for name in values}
    assert {key for key, row in rows.items() if row[1] == "-"} == set(rows) - defaults  # the keys left out


def study_parser_keys() -> set[str]:
    """Every key the study-file parser accepts, as the table writes them."""
    study = allowed(refusal(study_from_toml, "[study]\nno_such_key = 1\n"))
    grid = allowed(refusal(study_from_toml, "[grid]\nno_such_key = [1]\n"))
    assert set(grid) == set(design_keys()), "the [grid] takes the design file's keys"
    design = allowed(refusal(study_from_toml, "[[design]]\nno_such_key = 1\n"))
    search = allowed(refusal(study_from_toml,
                             '[search]\n"sheath.n_notches" = { low = 8, high = 12, no_such_key = 1 }\n'))
    keys = {f"study.{k}" for k in study} | {f"grid.{DESIGN_KEY}"} | {f"design.{k}" for k in design}
    return keys | {f"search.{DESIGN_KEY}.{k}" for k in search}


def test_the_study_table_lists_exactly_the_keys_the_study_parser_accepts():
    accepted = study_parser_keys()
    listed = set(documented("study-file.md"))
    assert listed - accepted == set(), "documented in docs/reference/study-file.md but refused by the parser"
    assert accepted - listed == set(), "accepted by models.study but missing from docs/reference/study-file.md"
    assert {key.split(".")[0] for key in listed} == set(TABLES)  # [study], [grid], [[design]], [search]


# Every key of the study table, used once: the parser takes them all together.
EVERY_STUDY_KEY = """
[study]
name = "every-key"
protocol = "paper"
configs = 100
rays = 10
seeds = [1, 2]
fibers = ["steerable", "angled:30"]
anatomies = ["phantom-1"]
target_regions = ["ventricles"]
baseline = "explicit"

[grid]
"sheath.n_notches" = [9, 10]

[[design]]
label = "explicit"
[design.sheath]
precurvature_deg = 5
[design.fiber]
numerical_aperture = 0.45
[design.traditional_fiber]
diameter_mm = 0.5
[design.angled_fiber]
beam_divergence_deg = 30

[search]
"sheath.n_notches" = { low = 8, high = 12, step = 2 }
"sheath.notch_height_mm" = { low = 0.15, high = 0.25, log = true }
"""


def test_a_study_of_every_documented_key_parses():
    study = study_from_toml(EVERY_STUDY_KEY)
    assert [p.label for p in study.designs] == ["n_notches=9", "n_notches=10", "explicit"]
    assert study.baseline == "explicit" and study.search["sheath.n_notches"] == (8, 12, 2, False)
    used = {f"study.{k}" for k in ("name", "protocol", "configs", "rays", "seeds", "fibers", "anatomies",
                                   "target_regions", "baseline")}
    used |= {f"grid.{DESIGN_KEY}", "design.label"} | {f"design.{t}" for t in
                                                      ("sheath", "fiber", "traditional_fiber", "angled_fiber")}
    used |= {f"search.{DESIGN_KEY}.{k}" for k in ("low", "high", "step", "log")}
    assert used == set(documented("study-file.md")), "the example above uses every documented key once"
