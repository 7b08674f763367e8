"""Subcommands of `larynx-sim` beyond the core ones in sim.cli.

Each module here defines `register(subparsers)`, which adds one or more subparsers
and sets `handler=` to a function `(args) -> exit code`. sim.cli finds them all; bad
input raises a LarynxSimError, which the CLI prints as one line with exit code 2.
"""
