"""Reading the user's input files: one place for the messages a missing, unreadable or
malformed file gets (always an InputFileError naming the file)."""

from __future__ import annotations

from pathlib import Path
import tomllib

from larynx_sim.models.errors import InputFileError


def read_text(path: str | Path, what: str, encoding: str = "utf-8") -> str:
    """The text of `path`; `what` names it in errors, e.g. "design file"."""
    try:
        return Path(path).read_text(encoding=encoding)
    except FileNotFoundError:
        raise InputFileError(f"{what} {str(path)!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(f"{what} {str(path)!r} cannot be read ({exc})") from None


def parse_toml(text: str, source: str) -> dict:
    """TOML text as a dict; `source` names it in errors."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputFileError(f"{source}: not valid TOML ({exc})") from None
