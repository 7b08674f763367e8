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
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8").splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


def machine_description() -> str:
    """One line: CPU model, logical cores, OS."""
    return f"{cpu_model()}, {os.cpu_count()} logical cores, {platform.system()} {platform.release()}"


def git_revision() -> dict[str, str | bool] | None:
    """The git commit of the source tree this package runs from and whether it has
    uncommitted changes: {"commit": ..., "dirty": ...}; None when it does not run from
    a checkout (a wheel install, even one inside somebody's repository)."""
    root = Path(__file__).resolve().parents[2]  # models/files/provenance.py -> the checkout

    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=5,
                              check=True, encoding="utf-8").stdout.strip()

    try:
        if Path(git("rev-parse", "--show-toplevel")).resolve() != root:
            return None
        commit = git("rev-parse", "HEAD")
        dirty = bool(git("status", "--porcelain", "--untracked-files=no"))
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": commit, "dirty": dirty} if commit else None


# Libraries whose version can change a number in a result: distribution name -> key.
_LIBRARIES = {"mujoco": "mujoco", "numpy": "numpy", "scipy": "scipy", "trimesh": "trimesh", "coacd": "coacd",
              "embreex": "embreex", "opencv-python-headless": "opencv"}


def versions() -> dict[str, object]:
    """Versions of larynx-sim, Python and every library that shapes a number, and the
    git revision (None outside a checkout)."""
    from importlib.metadata import PackageNotFoundError, version

    from larynx_sim.models import __version__ as larynx_sim_version

    out: dict[str, object] = {"larynx_sim": larynx_sim_version, "python": sys.version.split()[0]}
    for distribution, key in _LIBRARIES.items():
        try:
            out[key] = version(distribution)
        except PackageNotFoundError:
            out[key] = None
    if out["opencv"] is None:  # another OpenCV wheel (opencv-python, contrib) may provide cv2
        try:
            import cv2

            out["opencv"] = cv2.__version__
        except ImportError:
            pass
    out["git_revision"] = git_revision()
    return out
