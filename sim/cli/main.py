"""The `larynx-sim` command line.

Each subcommand is one module of sim.cli.commands, named after it, with a
`register(subparsers)`; COMMANDS lists them in the order `--help` shows them. `main`
turns every failure into one line on stderr:

- bad input (a LarynxSimError, or a command line argparse refuses): exit code 2;
- larynx-sim's own failure (an InternalError: the physics diverged, a settle did not
  converge, offscreen rendering failed; or any unexpected exception): exit code 1, with
  what to send in a report; the traceback only with `--debug`;
- Ctrl-C: "interrupted", exit code 130;
- a closed standard output (`>&-`), or one that cannot be written: one line, exit code 2
  (closed at the start) or 1 (a write that failed), never a lost output with exit code 0.
Warnings and log records of libraries (numpy, trimesh, GLFW, ...) reach stderr only with
`--debug`: larynx-sim's own line says what they are about.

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
    except _OutputLost as exc:
        return _lost_output_line(command, exc)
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
_debug = False  # --debug given: library warnings and log records are shown too


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Warnings of larynx-sim (a DesignWarning) as one line on stderr; those of libraries
    (numpy's overflow, trimesh's, GLFW's, ...) only with --debug: what they are about
    reaches the user as larynx-sim's own line (the refusal or the failure), not beside it."""
    from larynx_sim.models.sheath.design_checks import DesignWarning

    if issubclass(category, DesignWarning):
        print(f"larynx-sim: warning: {_one_line(message)}", file=sys.stderr if file is None else file)
    elif _debug:
        _default_showwarning(message, category, filename, lineno, file, line)


def _quiet_libraries(debug: bool) -> None:
    """Library log records (trimesh's, dask's, ...) on stderr only with --debug."""
    import logging

    root = logging.getLogger()
    if debug:
        logging.basicConfig(level=logging.WARNING, format="%(name)s: %(levelname)s: %(message)s")
    elif not root.handlers:
        root.addHandler(logging.NullHandler())  # no last-resort printing of WARNING records


def _stdout_closed() -> bool:
    """Whether standard output was closed when we started (`larynx-sim ... >&-`)."""
    if sys.stdout is None:  # Python's sys.stdout when descriptor 1 was closed at its start
        return True
    try:
        descriptor = sys.stdout.fileno()
    except (OSError, ValueError, AttributeError):
        return False  # an in-memory stream (a test's capture): it takes what is written
    try:
        os.fstat(descriptor)
    except OSError:
        return True
    return False


class _OutputLost(Exception):
    """Writing standard output failed (a full disk, a closed descriptor): not the input's fault."""


class _GuardedStdout:
    """sys.stdout whose failed writes raise _OutputLost (a gone reader stays a BrokenPipeError)."""

    def __init__(self, stream):
        self._stream = stream

    def _guard(self, call, *args):
        try:
            return call(*args)
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise _OutputLost(exc.strerror or str(exc)) from None

    def write(self, text):
        return self._guard(self._stream.write, text)

    def flush(self):
        return self._guard(self._stream.flush)

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _lost_output_line(command: str, exc: _OutputLost) -> int:
    print(f"larynx-sim {command}: error: standard output cannot be written ({exc}): the output is lost",
          file=sys.stderr)
    return EXIT_INTERNAL


def _flush_stdout(command: str) -> int:
    """Flush stdout at the end, so a failed write is never exit code 0."""
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_INTERNAL
    except _OutputLost as exc:
        return _lost_output_line(command, exc)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `larynx-sim`; returns the exit code (argparse exits itself for
    --help, --version and a command line it refuses)."""
    # Offscreen rendering needs the GL backend chosen before mujoco is first imported;
    # here, not at import, so that importing this module leaves the environment alone.
    global _debug
    os.environ.setdefault("MUJOCO_GL", "egl")
    warnings.showwarning = _show_warning
    if _stdout_closed():
        print("larynx-sim: error: standard output is closed: nothing could be written (redirect it to a file or to "
              "/dev/null instead)", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        args = build_parser().parse_args(argv)
    except KeyboardInterrupt:
        print("larynx-sim: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    _debug = bool(args.debug)
    _quiet_libraries(_debug)
    stdout, sys.stdout = sys.stdout, _GuardedStdout(sys.stdout)
    try:
        code = _run(args)
        return code or _flush_stdout(args.command)
    finally:
        sys.stdout = stdout


if __name__ == "__main__":
    sys.exit(main())
