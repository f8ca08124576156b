"""``sava monitor``: a live table of the running graph, from what it publishes (docs/observability.md).

On a terminal the table (``rich``) is redrawn once a second; otherwise one plain-text snapshot is printed
per second (``--once``: a single one), for scripts and tests. Cheap at import: rclpy and rich load in
:func:`run`.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from typing import Any

from sava_ros.cli.topic import add_domain_argument, domain_of


def _text_printer() -> Callable[[Any], None]:
    from sava_ros.introspect.monitor import render_text

    def show(snap: Any) -> None:
        print(render_text(snap) + "\n", flush=True)

    return show


def run(args: argparse.Namespace) -> int:
    from sava_ros.nodes.introspect import MonitorNode, run_tool

    domain = domain_of(args)
    if args.once or not sys.stdout.isatty():
        return run_tool(domain, lambda: MonitorNode(domain, _text_printer(), once=args.once))
    from rich.live import Live

    from sava_ros.introspect.monitor import render_rich

    with Live(auto_refresh=False, screen=False) as live:

        def show(snap: Any) -> None:
            live.update(render_rich(snap), refresh=True)

        return run_tool(domain, lambda: MonitorNode(domain, show))


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_domain_argument(p)
    p.add_argument(
        "--once", action="store_true", help="print one plain-text snapshot (after 2.5 s of listening) and exit"
    )


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "monitor",
        help="live table of the graph: topic rates, node states, latency, deadline misses, watchdog",
        description="Rates of every topic and each node's /diagnostics, refreshed once a second "
        "(plain text when not on a terminal). Reads only what the graph publishes.",
    )
    add_arguments(p)
    p.set_defaults(func=run)
