"""Reading the Markdown of the README and the guides in tests: tables, code blocks, images."""

from __future__ import annotations

import re


def _cells(line: str) -> list[str]:
    return [cell.strip() for cell in re.split(r"(?<!\\)\|", line.strip().strip("|"))]


def tables(text: str) -> list[list[list[str]]]:
    """Every pipe table outside code blocks: its rows of cells, header first, the --- row left out."""
    found, current, fenced = [], None, False
    for line in text.splitlines():
        if line.startswith("```"):
            fenced = not fenced
        if not fenced and line.lstrip().startswith("|"):
            if current is None:
                current = []
                found.append(current)
            if not re.fullmatch(r"\|?\s*:?-+:?\s*(\|\s*:?-+:?\s*)*\|?", line.strip()):
                current.append(_cells(line))
        else:
            current = None
    return found


def table_lines(text: str) -> list[str]:
    """The rows of every table as written, stripped (the separator rows left out)."""
    return ["| " + " | ".join(row) + " |" for table in tables(text) for row in table]


def code_blocks(text: str, language: str) -> list[str]:
    """The fenced code blocks of one language, in order."""
    return re.findall(rf"^```{language}\n(.*?)^```", text, re.S | re.M)


def images(text: str) -> list[str]:
    """The target of every Markdown image."""
    return re.findall(r"!\[[^\]]*\]\(([^)\s]+)\)", text)


def links(text: str) -> list[str]:
    """The target of every Markdown link that is not an image."""
    return re.findall(r"(?<!!)\[[^\]]*\]\(([^)\s]+)\)", text)


def code_name(cell: str) -> str | None:
    """The name in a cell that is one code span (`sheath.n_notches`), else None."""
    match = re.fullmatch(r"`([^`]+)`", cell)
    return match.group(1) if match else None
