"""Sphinx configuration of larynx-sim's documentation (furo theme, MyST Markdown guides,
an API reference generated from the docstrings).

Build it (offline; warnings are errors, unresolved internal references too):

    pip install -e ".[docs]"
    sphinx-build -W --keep-going -n -b html docs docs/_build/html

then open docs/_build/html/index.html from disk. The API pages are generated into
docs/api/generated/ at each build (not kept in git).
"""

from __future__ import annotations

from importlib.metadata import version as _version
from pathlib import Path
import shutil
import sys

sys.path.insert(0, str(Path(__file__).parent / "_ext"))
# generated afresh at each build: stubs of a module since moved or removed would break it
shutil.rmtree(Path(__file__).parent / "api" / "generated", ignore_errors=True)

project = "larynx-sim"
author = "the larynx-sim authors"
copyright = "2026, the larynx-sim authors"  # noqa: A001 -- Sphinx's name
release = _version("larynx-sim")  # the one version, pyproject's, through the installed metadata
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "plain_docstrings",  # the house's plain-text docstrings read as reST (docs/_ext)
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = ["_build", "README.md"]
templates_path = ["_templates"]

# Markdown: headings get anchors down to ###, so guides link to a section as page.md#section
myst_heading_anchors = 3
myst_enable_extensions = ["colon_fence"]

# The API reference: one page per module, from its docstring and its documented members.
autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"members": True, "member-order": "bysource", "ignore-module-all": True}
autodoc_typehints = "signature"
autodoc_preserve_defaults = True  # signatures show `configs=10_000`, not the evaluated value
# Docstrings write code and names in single backticks, as in Markdown: show them as code.
default_role = "literal"

# Every cross-reference to our own objects must resolve; third-party and standard-library
# names in signatures are not documented here (no network for other projects' inventories).
nitpicky = True
nitpick_ignore_regex = [(r"py:.*", r"(?!larynx_sim\.).*"),  # not ours
                        (r"py:.*", r"larynx_sim\..*\._\w+")]  # our private helpers, undocumented
suppress_warnings = []

html_theme = "furo"
html_title = f"larynx-sim {release}"
html_static_path = []
html_show_sourcelink = False
html_copy_source = False
html_last_updated_fmt = None  # no build date on the pages: the same sources give the same site
