"""Entry point of the ``sava`` command.

Each subcommand lives in its own module of this package and exposes ``register(subparsers)``, which adds
its parser and sets ``func`` (taking the parsed namespace, returning an exit code). A ``SavaError``
raised anywhere below becomes one line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from sava_ros.errors import SavaError
from sava_ros.files import one_line

#: Subcommand modules, in the order ``sava --help`` lists them. Add a line to add a command group.
SUBCOMMAND_MODULES: tuple[str, ...] = (
    "sava_ros.cli.simulate",
    "sava_ros.cli.tune",
    "sava_ros.cli.sweep",
    "sava_ros.cli.graph",
    "sava_ros.cli.bag",
    "sava_ros.cli.reproduce",
    "sava_ros.cli.analyze",
    "sava_ros.cli.topic",
    "sava_ros.cli.node",
    "sava_ros.cli.monitor",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sava",
        description="Semi-active seat/suspension (SAVA) simulation, ROS 2 graph and analysis tools.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in SUBCOMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except SavaError as err:
        print(f"sava {args.command}: error: {one_line(str(err))}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into head & co.
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print(f"sava {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
