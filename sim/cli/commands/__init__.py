"""One module per subcommand of `larynx-sim`, named after it (`measure_angle` is
`measure-angle`).

Each defines `register(subparsers)`, which adds its subparser and sets `handler=` to a
function `(args) -> exit code`; sim.cli.main.COMMANDS lists them in `--help` order. Bad
input raises a LarynxSimError, which the CLI prints as one line with exit code 2.
"""
