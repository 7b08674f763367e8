"""`larynx-sim <command> --help` for every subcommand the parser has, in process.

The commands come from the parser itself (sim.cli.main.build_parser, which also loads
sim/cli/commands/), so a new subcommand is covered the day it is added. Help text is
formatted only when asked for, so a bad help string (a stray % or a default that does
not format) would otherwise first fail in a user's hands.
"""

import argparse

import pytest

from larynx_sim.sim.cli.main import build_parser, main

# The flags a user reaches for first; each command's help must still name them. Other
# commands the parser has are checked against their own flags only.
MAIN_FLAGS = {
    "kinematics": ["--design", "--json", "--compare-sim", "--step-mm"],
    "build": ["--out", "--fiber", "--anatomy", "--sheath-only", "--design"],
    "bench": ["--only", "--repeats", "--anatomy", "--json"],
    "coverage": ["--anatomy", "--fiber", "--protocol", "--configs", "--rays", "--seeds", "--seed", "--out",
                 "--workers", "--json", "--design", "--calibration"],
    "render": ["--trajectory", "--camera", "--out", "--still", "--anatomy", "--fiber"],
    "phantom": ["--registration", "--tip-poses", "--rays", "--out"],
    "register": ["--phantom-fiducials", "--mesh-fiducials", "--out"],
    "actuate": ["--dl-mm", "--advance-mm", "--roll-deg", "--from-turns"],
    "calibrate": ["--out", "--json"],
    "measure-angle": ["--mm-per-px", "--json"],
    "teleop": ["--anatomy", "--fiber", "--print-keys"],
    "sweep": ["--out", "--scheduler", "--workers", "--resume", "--json"],
    "optimize": ["--trials", "--seed", "--out", "--scheduler", "--workers", "--json"],
    "reach": ["--target-mm", "--region", "--faces", "--instrument", "--configs", "--out", "--json"],
    "report": ["--max-faces"],
    "import-ct": ["--out", "--threshold-hu", "--seed-mm", "--label", "--label-value", "--edge-mm", "--series"],
    "place": ["--anatomy", "--out", "--margin-mm", "--superior-axis", "--above-glottis-mm", "--max-tilt-deg"],
}


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(action.choices)


SUBPARSERS = _subparsers(build_parser())


def _documented(parser: argparse.ArgumentParser) -> list[str]:
    """What the help of `parser` must show: each flag's longest option string, and each
    positional's name, except those hidden on purpose (help=SUPPRESS)."""
    names = []
    for action in parser._actions:
        if action.help == argparse.SUPPRESS or isinstance(action, argparse._HelpAction):
            continue
        if action.option_strings:
            names.append(max(action.option_strings, key=len))
        else:
            names.append(action.metavar or action.dest)
    return names


def _help(capsys, monkeypatch, argv: list[str]) -> str:
    monkeypatch.setenv("COLUMNS", "100")  # the same wrapping on every terminal
    monkeypatch.setenv("NO_COLOR", "1")  # argparse of Python >= 3.14 colours help on a terminal
    with pytest.raises(SystemExit) as exc:
        main(argv)
    out, err = capsys.readouterr()
    assert exc.value.code == 0, f"{' '.join(argv)} exited {exc.value.code}: {err}"
    assert err == ""
    return out


def test_the_parser_has_the_known_subcommands():
    assert set(MAIN_FLAGS) <= set(SUBPARSERS), f"missing: {sorted(set(MAIN_FLAGS) - set(SUBPARSERS))}"


def test_top_level_help_lists_every_subcommand(capsys, monkeypatch):
    out = _help(capsys, monkeypatch, ["--help"])
    assert out.startswith("usage: larynx-sim")
    for command in SUBPARSERS:
        assert command in out, command


@pytest.mark.parametrize("command", sorted(SUBPARSERS))
def test_subcommand_help_exits_0_and_names_its_flags(capsys, monkeypatch, command):
    out = _help(capsys, monkeypatch, [command, "--help"])
    assert out.startswith(f"usage: larynx-sim {command}")
    expected = _documented(SUBPARSERS[command]) + MAIN_FLAGS.get(command, [])
    missing = [name for name in expected if name not in out]
    assert not missing, f"`larynx-sim {command} --help` does not name {missing}"
    for flag in MAIN_FLAGS.get(command, []):  # and the main flags are the command's own, not only text
        assert flag in {s for a in SUBPARSERS[command]._actions for s in a.option_strings}, flag
