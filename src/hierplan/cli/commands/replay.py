"""``hierplan replay BAG [--topics ...] [--rate R]``: republish a recording with its timing."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from typing import Any

from hierplan.bag import BagError, open_bag
from hierplan.cli import EXIT_INVALID, EXIT_OK


def register(sub: Any) -> None:
    """Add the ``replay`` subcommand."""
    p: argparse.ArgumentParser = sub.add_parser(
        "replay",
        help="republish a rosbag2 recording with its original timing",
        description=(
            "Publish the messages of BAG (or only --topics) again with their recorded relative "
            "timing divided by --rate, each topic with the QoS its publishers offered when it "
            "was recorded (e.g. image_raw best effort, feasible_sets transient local). Feed a "
            "recorded image_raw to localiser and the planners to reproduce a run. Exit 2 when the "
            "bag is missing or corrupt."
        ),
    )
    p.add_argument("bag", help="the bag directory (the one with metadata.yaml)")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="replay only these topics")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1)")
    p.add_argument(
        "--delay",
        type=float,
        default=1.0,
        metavar="S",
        help="wait S seconds after creating the publishers, for discovery (default 1)",
    )
    p.add_argument(
        "--wait-for-subscribers",
        type=float,
        default=0.0,
        metavar="S",
        help="before starting, wait up to S seconds until every replayed topic has a subscriber",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Replay the bag to its end or until SIGINT/SIGTERM."""
    if not args.rate > 0:
        print(f"hierplan replay: --rate must be > 0, got {args.rate}", file=sys.stderr)
        return EXIT_INVALID
    try:
        bag = open_bag(args.bag)
    except BagError as exc:
        print(f"hierplan replay: {exc}", file=sys.stderr)
        return EXIT_INVALID
    from hierplan.ros.bag import Replayer, ros_session

    stop = threading.Event()

    def on_signal(signum: int, frame: object) -> None:
        stop.set()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        with bag, ros_session("hierplan_replayer") as ses:
            player = Replayer(ses.node, bag, args.topics, args.rate, args.delay)
            if args.wait_for_subscribers > 0 and not player.wait_for_subscribers(
                args.wait_for_subscribers, stop
            ):
                print("not every topic has a subscriber yet; replaying anyway", flush=True)
            names = ", ".join(t.topic for t in player.topics)
            print(f"replaying {args.bag} at rate {args.rate:g}: {names}", flush=True)
            count = player.run(stop)
            # Give reliable subscribers a moment to take the last samples before we vanish.
            ses.spin_for(0.5)
    except BagError as exc:
        print(f"hierplan replay: {exc}", file=sys.stderr)
        return EXIT_INVALID
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    print(f"published {count} messages")
    return EXIT_OK
