"""The `larynx-sim` command line, on top of everything; nothing imports it.

- main: `main(argv)`, the entry point: the parser, one line per failure and the exit
  codes (2 bad input, 1 our failure, 130 interrupted);
- options: the options and checks the subcommands share;
- commands: one module per subcommand, named after it, each with `register(subparsers)`.
"""
