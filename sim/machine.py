"""What ran a result: CPU model and library versions, recorded in every output."""

from __future__ import annotations

import os
from pathlib import Path
import platform
import subprocess
import sys


def cpu_model() -> str:
    """The CPU's model name (from /proc/cpuinfo on Linux), else platform's best guess."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


def machine_description() -> str:
    """One line: CPU model, logical cores, OS."""
    return f"{cpu_model()}, {os.cpu_count()} logical cores, {platform.system()} {platform.release()}"


def git_revision() -> str | None:
    """The git commit of the source tree this package runs from, if it is a checkout."""
    root = Path(__file__).resolve().parent.parent
    try:
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=5, check=True)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def versions() -> dict[str, str | None]:
    """Versions of Python and the libraries that shape results, and the git revision."""
    import mujoco
    import numpy
    import trimesh

    from models import __version__ as larynx_sim_version

    return {
        "larynx_sim": larynx_sim_version,
        "python": sys.version.split()[0],
        "mujoco": mujoco.__version__,
        "numpy": numpy.__version__,
        "trimesh": trimesh.__version__,
        "git_revision": git_revision(),
    }
