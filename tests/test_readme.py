"""The README is the front door: short, with the set-up commands as they are, every
subcommand in its table, links that resolve, and every figure it shows (a table of
numbers, a picture) also in the guides, where the lead merges new figures too."""

from larynx_sim.sim.cli.main import COMMANDS
from tests.docs.markdown import images, links, table_lines, tables
from tests.paths import ROOT

README = ROOT / "README.md"
MAX_LINES = 200
SET_UP = '```bash\npip install -e ".[test]" && larynx-sim coverage\npytest\n```'


def docs_text() -> str:
    return "\n".join(p.read_text(encoding="utf-8") for p in sorted((ROOT / "docs").rglob("*.md")))


def subcommands() -> list[str]:
    """larynx-sim's subcommands as typed (COMMANDS names their modules: measure_angle)."""
    return [name.replace("_", "-") for name in COMMANDS]


def test_the_readme_is_short_and_starts_with_the_two_set_up_commands():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= MAX_LINES, f"README.md has {len(text.splitlines())} lines: at most {MAX_LINES}"
    assert SET_UP in text and text.index(SET_UP) < text.index("\n## ")


def test_every_subcommand_is_in_the_readme_table_and_the_command_reference():
    names = subcommands()
    assert len(names) >= 15
    readme = README.read_text(encoding="utf-8")
    first_cells = {row[0].strip("`").split()[1] for table in tables(readme) for row in table[1:]
                   if row[0].startswith("`larynx-sim ")}
    assert set(names) - first_cells == set(), "subcommands missing from the README's table"
    reference = (ROOT / "docs" / "reference" / "commands.md").read_text(encoding="utf-8")
    assert [name for name in names if f"`larynx-sim {name}" not in reference] == []


def test_every_figure_of_the_readme_is_in_the_guides():
    text, guides = README.read_text(encoding="utf-8"), docs_text()
    command_table = {"| command | what it does |"}
    rows = [row for row in table_lines(text) if row not in command_table and not row.startswith("| `larynx-sim ")]
    assert len(rows) >= 10  # Table II and the speed table
    in_guides = set(table_lines(guides))
    assert [row for row in rows if row not in in_guides] == [], "README table rows that no guide has"
    pictures = images(text)
    assert pictures and all((ROOT / p).is_file() for p in pictures)
    assert [p for p in pictures if p.rsplit("/", 1)[-1] not in guides] == [], "README pictures that no guide shows"


def test_the_readme_links_resolve():
    local = [link.split("#")[0] for link in links(README.read_text(encoding="utf-8")) if "://" not in link]
    assert local and [link for link in local if link and not (ROOT / link).exists()] == []
