"""``hierplan bag-info BAG``: summarise a rosbag2 recording."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from hierplan.bag import BagError, bag_info
from hierplan.cli import EXIT_INVALID, EXIT_OK


def register(sub: Any) -> None:
    """Add the ``bag-info`` subcommand."""
    p: argparse.ArgumentParser = sub.add_parser(
        "bag-info",
        help="summarise a rosbag2 recording (duration, topics, types, counts, storage)",
        description=(
            "Print a rosbag2 recording's storage (mcap or sqlite3), duration, message count and, "
            "per topic, its type, count and recorded QoS. Exit 2 when the bag is missing or "
            "corrupt."
        ),
    )
    p.add_argument("bag", help="the bag directory (the one with metadata.yaml)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the summary of ``args.bag``."""
    try:
        info = bag_info(args.bag)
    except BagError as exc:
        print(f"hierplan bag-info: {exc}", file=sys.stderr)
        return EXIT_INVALID
    print(info.format())
    return EXIT_OK
