"""The house's docstrings, read as reStructuredText by autodoc.

larynx-sim's docstrings are written to read well as plain text (`help()`, an editor):
hanging-indented continuation lines, a list right under its lead-in line, `name: what
it is [unit]` lines for fields and arguments, |x| for a norm. reStructuredText reads
those as errors (unexpected indentation, a list without a blank line, a substitution).
This extension rewrites each docstring's lines before Sphinx parses them, without
changing a word:

- a line indented deeper than the text of the line above it continues that line
  (joined to it);
- two or more `name: text` lines in a row become a list, so each stays on its own line;
- a list gets a blank line before and after it;
- `|` and a `*` that cannot open or close emphasis are escaped, and a closing backtick
  followed by a letter or `^` gets the escaped space reStructuredText needs.

Literal blocks (after `::`) and the reST the docstrings already use (``code``,
:class:`roles`, *emphasis*) are left as they are. Whatever this does not cover still
fails the build (`sphinx-build -W`), so a docstring is never rendered wrong in silence.
"""

from __future__ import annotations

import re

_BULLET = re.compile(r"^(\s*)([-*+]|\d+[.)])\s+")
_FIELD = re.compile(r"^(\s*)([A-Za-z_][\w.]*(?:, [A-Za-z_][\w.]*)*): \S")
_BACKTICKS = re.compile(r"(``.*?``|`[^`]*`(?:_)?)")


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def _text_indent(line: str) -> int:
    """Where the text of `line` starts: after its bullet for a list item."""
    bullet = _BULLET.match(line)
    return bullet.end() if bullet else _indent(line)


def _blocks(lines: list[str]):
    """(is_literal, lines) runs: literal blocks after a `::` line kept apart."""
    out, i = [], 0
    while i < len(lines):
        line = lines[i]
        out.append((False, [line]))
        i += 1
        if line.rstrip().endswith("::"):
            base, literal = _indent(line), []
            while i < len(lines) and (not lines[i].strip() or _indent(lines[i]) > base):
                literal.append(lines[i])
                i += 1
            trailing = []
            while literal and not literal[-1].strip():
                trailing.append(literal.pop())
            out.append((True, literal))
            out.extend((False, [blank]) for blank in trailing)
    return out


def _join_continuations(lines: list[str]) -> list[str]:
    out: list[str] = []
    for line in lines:
        if out and line.strip() and out[-1].strip() and _indent(line) > _text_indent(out[-1]) \
                and not _BULLET.match(line):
            out[-1] = out[-1].rstrip() + " " + line.strip()
        else:
            out.append(line)
    return out


def _fields_as_lists(lines: list[str]) -> list[str]:
    """Runs of two or more `name: text` lines at one indent -> list items."""
    out, i = [], 0
    while i < len(lines):
        j = i
        while j < len(lines) and _FIELD.match(lines[j]) and not _BULLET.match(lines[j]) \
                and _indent(lines[j]) == _indent(lines[i]):
            j += 1
        if j - i >= 2:
            out.extend(f"{' ' * _indent(line)}- {line.strip()}" for line in lines[i:j])
            i = j
        else:
            out.append(lines[i])
            i += 1
    return out


def _separate_lists(lines: list[str]) -> list[str]:
    """A blank line before a list that follows a paragraph and after one a paragraph follows."""
    out: list[str] = []
    list_indent = None  # indent of the bullets of the list the previous line belongs to
    for line in lines:
        if not line.strip():
            out.append(line)
            continue
        bullet = _BULLET.match(line)
        if bullet:
            if out and out[-1].strip() and list_indent != _indent(line) and \
                    (list_indent is None or _indent(line) <= list_indent):
                out.append("")
            list_indent = _indent(line) if list_indent is None or _indent(line) <= list_indent else list_indent
        elif list_indent is not None and _indent(line) <= list_indent:
            if out and out[-1].strip():
                out.append("")
            list_indent = None
        out.append(line)
    return out


def _escape(text: str) -> str:
    text = text.replace("|", r"\|")
    return re.sub(r"(?<![\w*\\])\*(?=[\s./)\],]|$)", r"\*", text)


def _inline(line: str) -> str:
    parts = _BACKTICKS.split(line)
    for k in range(0, len(parts), 2):  # text between code spans
        parts[k] = _escape(parts[k])
    for k in range(1, len(parts), 2):  # a code span followed by a letter or ^
        if k + 1 < len(parts) and re.match(r"[\w^]", parts[k + 1]):
            parts[k] += "\\ "
    return "".join(parts)


def plain_to_rest(lines: list[str]) -> list[str]:
    out: list[str] = []
    pending: list[str] = []

    def flush():
        prose = _separate_lists(_fields_as_lists(_join_continuations(pending)))
        out.extend(_inline(line) for line in prose)
        pending.clear()

    for literal, block in _blocks(lines):
        if literal:
            flush()
            out.extend(block)
        else:
            pending.extend(block)
    flush()
    return out


def _process(app, what, name, obj, options, lines: list[str]) -> None:
    lines[:] = plain_to_rest(lines)


def setup(app):
    app.connect("autodoc-process-docstring", _process)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
