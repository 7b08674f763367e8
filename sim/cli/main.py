"""The `larynx-sim` command line.

Each subcommand is one module of sim.cli.commands, named after it, with a
`register(subparsers)`; COMMANDS lists them in the order `--help` shows them. `main`
turns every failure into one line on stderr:

- bad input (a LarynxSimError, or a command line argparse refuses): exit code 2;
- larynx-sim's own failure (an InternalError: the physics diverged, a settle did not
  converge, offscreen rendering failed; or any unexpected exception): exit code 1, with
  what to send in a report; the traceback only with `--debug`;
- Ctrl-C: "interrupted", exit code 130.

Output flags are checked before anything is computed (models.files.atomic_files).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import importlib
import os
import sys
import traceback
import warnings

from larynx_sim.models.errors import LarynxSimError

EXIT_INTERNAL, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 1, 2, 130
DEBUG_HELP = "on a failure, also print the Python traceback (for a bug report)"
# the core four first, then the others by name
COMMANDS = ("kinematics", "build", "bench", "coverage", "actuate", "calibrate", "measure_angle", "optimize",
            "phantom", "reach", "register", "render", "report", "sweep", "teleop", "import_ct", "place")


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser that refuses a command line in one line, with a pointer to
    --help, instead of the usage block (exit code 2)."""

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {_one_line(message)} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    from larynx_sim.models import __version__

    parser = OneLineParser(
        prog="larynx-sim",
        description="Simulator of a tendon-driven notched Nitinol sheath that steers a laser "
                    "fiber out of a flexible laryngoscope.")
    parser.add_argument("--version", action="version", version=f"larynx-sim {__version__}")
    parser.add_argument("--debug", action="store_true", help=DEBUG_HELP)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in COMMANDS:
        importlib.import_module(f"larynx_sim.sim.cli.commands.{module}").register(sub)
    for subparser in sub.choices.values():  # --debug after the command too
        subparser.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=DEBUG_HELP)
    return parser


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


def _bad_gl_variable(exc: Exception) -> bool:
    """Whether `exc` is mujoco refusing the user's MUJOCO_GL at its import (bad input)."""
    return isinstance(exc, RuntimeError) and str(exc).startswith("invalid value for environment variable MUJOCO_GL")


def _versions_line() -> str:
    """larynx-sim, mujoco and python versions, without importing mujoco."""
    from importlib.metadata import PackageNotFoundError, version
    import platform

    from larynx_sim.models import __version__

    try:
        mujoco_version = version("mujoco")
    except PackageNotFoundError:
        mujoco_version = "not installed"
    return f"larynx-sim {__version__}, mujoco {mujoco_version}, python {platform.python_version()}"


def internal_error_line(command: str, exc: BaseException, debug: bool = False) -> str:
    """The one line of larynx-sim's own failure: what failed, and what to report."""
    return (f"larynx-sim {command}: internal error: {type(exc).__name__}: {_one_line(exc)} -- this is a failure "
            f"of larynx-sim, not of your input: please report it with the full command line and these versions: "
            f"{_versions_line()}" + ("" if debug else " (add --debug for the traceback)"))


def _run(args: argparse.Namespace) -> int:
    """The handler's exit code, every failure one line on stderr (see the module doc)."""
    command = args.command
    try:
        return args.handler(args)
    except KeyboardInterrupt:
        if args.debug:
            traceback.print_exc()
        print(f"larynx-sim {command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # the reader (e.g. `| head`) left: stop quietly, as Unix tools do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_INTERNAL
    except Exception as exc:
        if args.debug:
            traceback.print_exc()
        if isinstance(exc, LarynxSimError):
            print(f"larynx-sim {command}: error: {_one_line(exc)}", file=sys.stderr)
            return EXIT_BAD_INPUT
        if _bad_gl_variable(exc):
            print(f"larynx-sim {command}: error: {_one_line(exc)} (set MUJOCO_GL to egl, osmesa or glfw, "
                  f"or leave it unset)", file=sys.stderr)
            return EXIT_BAD_INPUT
        print(internal_error_line(command, exc, args.debug), file=sys.stderr)
        return EXIT_INTERNAL


_default_showwarning = warnings.showwarning


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Warnings of larynx-sim (a DesignWarning) as one line on stderr; others as Python shows them."""
    from larynx_sim.models.sheath.design_checks import DesignWarning

    if issubclass(category, DesignWarning):
        print(f"larynx-sim: warning: {_one_line(message)}", file=sys.stderr if file is None else file)
    else:
        _default_showwarning(message, category, filename, lineno, file, line)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `larynx-sim`; returns the exit code (argparse exits itself for
    --help, --version and a command line it refuses)."""
    # Offscreen rendering needs the GL backend chosen before mujoco is first imported;
    # here, not at import, so that importing this module leaves the environment alone.
    os.environ.setdefault("MUJOCO_GL", "egl")
    warnings.showwarning = _show_warning
    try:
        args = build_parser().parse_args(argv)
    except KeyboardInterrupt:
        print("larynx-sim: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    return _run(args)


if __name__ == "__main__":
    sys.exit(main())
