"""The ``sava`` command line: one module per subcommand group, each exposing ``register(subparsers)``."""
