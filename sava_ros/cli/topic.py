"""``sava topic list|echo|hz``: the ros2 CLI's introspection in the graph's DDS domain, without the ros2 CLI.

Cheap at import (``sava --help`` loads every subcommand): rclpy and the tools are imported in the handlers.
"""

from __future__ import annotations

import argparse
import os

from sava_ros.cli.options import field_type

#: The range of a wait the tools take: a time span like the player's subscriber wait (> 0, <= 1 h).
WAIT = field_type("sava_ros.runconfig:PlayOptions", "wait_timeout")

#: FastDDS derives UDP ports from the domain id (7400 + 250 * id + offsets < 65536): ids 0-232.
MAX_DOMAIN_ID = 232


def domain_id(text: str) -> int:
    """argparse type of ``--domain``: an integer 0-232."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a DDS domain id (an integer 0-{MAX_DOMAIN_ID})") from None
    if not 0 <= value <= MAX_DOMAIN_ID:
        raise argparse.ArgumentTypeError(f"DDS domain id {value} is outside 0-{MAX_DOMAIN_ID}")
    return value


def default_domain() -> int:
    """``$ROS_DOMAIN_ID`` (what every ROS tool of this shell uses), else 0 (ROS's default)."""
    text = os.environ.get("ROS_DOMAIN_ID", "").strip()
    try:
        return domain_id(text) if text else 0
    except argparse.ArgumentTypeError:
        return 0


def add_domain_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--domain",
        type=domain_id,
        default=None,
        metavar="N",
        help="DDS domain of the graph: the one `sava graph` prints at its start "
        "(default $ROS_DOMAIN_ID, else 0); discovery stays on this host, as the graph's",
    )


def domain_of(args: argparse.Namespace) -> int:
    return default_domain() if args.domain is None else int(args.domain)


def add_timeout_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--timeout",
        type=WAIT,
        default=5.0,
        metavar="S",
        help="how long to look for the topic before giving up [s] (default %(default)s)",
    )


def add_spin_time_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--spin-time",
        type=WAIT,
        default=3.0,
        metavar="S",
        help="look at the graph at least this long (then until the list stops changing) [s]: a busy "
        "participant may answer only at its next discovery announcement, every 3 s (default %(default)s)",
    )


def _list(args: argparse.Namespace) -> int:
    from sava_ros.nodes.introspect import ListNode, run_tool

    return run_tool(domain_of(args), lambda: ListNode("topics", show_types=args.show_types, spin_time_s=args.spin_time))


def _echo(args: argparse.Namespace) -> int:
    from sava_ros.nodes.introspect import EchoNode, run_tool

    domain = domain_of(args)
    return run_tool(domain, lambda: EchoNode(args.topic, domain, once=args.once, csv=args.csv, timeout_s=args.timeout))


def _hz(args: argparse.Namespace) -> int:
    from sava_ros.nodes.introspect import HzNode, run_tool

    if args.window < 1:
        from sava_ros.errors import ParameterError

        raise ParameterError("--window", f"must be at least 1 message interval, got {args.window}")
    domain = domain_of(args)
    return run_tool(domain, lambda: HzNode(args.topic, domain, window=args.window, timeout_s=args.timeout))


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "topic",
        help="list, echo and measure the rate of the graph's topics (like ros2 topic)",
        description="The ros2 topic verbs list, echo and hz in the graph's DDS domain (docs/observability.md).",
    )
    verbs = p.add_subparsers(dest="verb", metavar="VERB", required=True)

    lst = verbs.add_parser("list", help="one topic name per line (-t: with its type)")
    lst.add_argument("-t", "--show-types", action="store_true", help="print each topic's type in brackets")
    add_domain_argument(lst)
    add_spin_time_argument(lst)
    lst.set_defaults(func=_list)

    echo = verbs.add_parser("echo", help="print each message as YAML (--csv: as CSV rows)")
    echo.add_argument("topic", help="topic name, e.g. /sava/valve_cmd")
    echo.add_argument("--once", action="store_true", help="print the first message and exit")
    echo.add_argument(
        "--csv",
        action="store_true",
        help="a header, then one row per message: the columns of `sava bag export --csv` "
        "(JointState: <entry>.position/velocity/effort per entry)",
    )
    add_domain_argument(echo)
    add_timeout_argument(echo)
    echo.set_defaults(func=_echo)

    hz = verbs.add_parser("hz", help="average rate, min/max interval, std dev, once a second")
    hz.add_argument("topic", help="topic name, e.g. /sava/state")
    hz.add_argument(
        "-w", "--window", type=int, default=10_000, help="intervals the statistics span (default %(default)s)"
    )
    add_domain_argument(hz)
    add_timeout_argument(hz)
    hz.set_defaults(func=_hz)
