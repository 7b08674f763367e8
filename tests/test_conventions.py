"""The conventions of research software, checked against the one place each fact lives:
the licence file says what pyproject says, the citation file names this version and the
paper it reproduces, and the changelog has this version."""

import re
import tomllib

import pytest
import yaml

from tests.paths import ROOT

PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
VERSION = PYPROJECT["project"]["version"]
PAPER = ROOT.parent / "shared" / "reference" / "000_76179f6d0565efda.txt"  # the paper's LaTeX source


def test_the_licence_file_is_the_licence_pyproject_declares():
    declared = PYPROJECT["project"]["license"]["text"]
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert declared == "MIT" and text.startswith("MIT License\n")
    assert "Permission is hereby granted, free of charge" in text and "WITHOUT WARRANTY OF ANY KIND" in text


def test_the_citation_file_names_this_version_and_the_paper():
    citation = yaml.safe_load((ROOT / "CITATION.cff").read_text(encoding="utf-8"))
    assert citation["cff-version"] == "1.2.0" and citation["type"] == "software"
    assert citation["version"] == VERSION and citation["license"] == PYPROJECT["project"]["license"]["text"]
    assert citation["title"].startswith("larynx-sim") and citation["authors"]
    (paper,) = [r for r in citation["references"] if r["type"] == "conference-paper"]
    assert paper["title"].startswith("Light in the Larynx") and paper["year"] == 2022
    if not PAPER.is_file():
        pytest.skip(f"{PAPER} is absent: the title and authors are not compared with the paper's source")
    source = PAPER.read_text(encoding="utf-8")
    title = " ".join(re.search(r"\\title\{\\LARGE \\bf\s*(.*?)\s*\}", source, re.S).group(1).split())
    authors = re.search(r"\\author\{(.*?)\\thanks", source, re.S).group(1)
    assert paper["title"] == title
    names = [" ".join(n.split()) for n in re.split(r",|\band\b", re.sub(r"%.*|\\\\", "", authors)) if n.strip()]
    assert [f"{a['given-names']} {a['family-names']}" for a in paper["authors"]] == names


def test_the_changelog_keeps_a_changelog_from_this_version():
    text = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    assert text.startswith("# Changelog\n") and "keepachangelog.com" in text
    versions = re.findall(r"^## \[([^\]]+)\](?: - (\d{4}-\d{2}-\d{2}))?$", text, re.M)
    assert versions[0] == ("Unreleased", "") and (VERSION, versions[1][1]) == versions[1] and versions[1][1]
    headings = set(re.findall(r"^### (\w+)$", text, re.M))
    assert headings and headings <= {"Added", "Changed", "Deprecated", "Removed", "Fixed", "Security"}


def test_the_docs_extra_holds_the_documentation_tools():
    extras = PYPROJECT["project"]["optional-dependencies"]
    names = {re.split(r"[<>=\[]", requirement)[0] for requirement in extras["docs"]}
    assert names == {"sphinx", "furo", "myst-parser"} and names <= {re.split(r"[<>=\[]", r)[0] for r in extras["test"]}
