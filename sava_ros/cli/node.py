"""``sava node list``: the graph's nodes, one full name per line (like ``ros2 node list``)."""

from __future__ import annotations

import argparse

from sava_ros.cli.topic import add_domain_argument, add_spin_time_argument, domain_of


def _list(args: argparse.Namespace) -> int:
    from sava_ros.nodes.introspect import ListNode, run_tool

    return run_tool(domain_of(args), lambda: ListNode("nodes", hidden=args.all, spin_time_s=args.spin_time))


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("node", help="list the graph's nodes (like ros2 node list)")
    verbs = p.add_subparsers(dest="verb", metavar="VERB", required=True)
    lst = verbs.add_parser("list", help="one node name per line")
    lst.add_argument("-a", "--all", action="store_true", help="also hidden nodes (names starting with _: tools)")
    add_domain_argument(lst)
    add_spin_time_argument(lst)
    lst.set_defaults(func=_list)
