"""The on-disk cache folder.

Where: ``$LARYNX_SIM_CACHE`` if set, else ``$XDG_CACHE_HOME/larynx-sim``, else
``~/.cache/larynx-sim``. Files go in with models.files.atomic_files (a temporary name in the
same folder, then a rename), so a reader never sees half a file.
"""

from __future__ import annotations

import os
from pathlib import Path

from larynx_sim.models.errors import InputFileError

__all__ = ["CACHE_ENV", "cache_dir"]

CACHE_ENV = "LARYNX_SIM_CACHE"


def cache_dir() -> Path:
    """The cache folder, created on demand."""
    explicit = os.environ.get(CACHE_ENV)
    if explicit:
        path = Path(explicit).expanduser()
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
        path = base / "larynx-sim"
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputFileError(
            f"cache folder '{path}' cannot be created ({exc.strerror}); "
            f"set {CACHE_ENV} to a writable folder"
        ) from None
    return path
