"""``hierplan record OUT [--topics ...] [--duration S]``: record DDS topics into a rosbag2 bag."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from typing import Any

from hierplan.bag import STORAGES_DOC, BagError, BagWriter
from hierplan.cli import EXIT_INVALID, EXIT_OK


def register(sub: Any) -> None:
    """Add the ``record`` subcommand."""
    p: argparse.ArgumentParser = sub.add_parser(
        "record",
        help="record topics into a rosbag2 bag (MCAP)",
        description=(
            "Record every topic that has a publisher (or only --topics) into a new rosbag2 "
            "directory OUT, re-discovering topics every 0.2 s; each topic is subscribed with a "
            "QoS compatible with its publishers, whose offered QoS is stored in the metadata. "
            f"Stops after --duration seconds or on Ctrl-C. Storage: {STORAGES_DOC}."
        ),
    )
    p.add_argument("out", help="the bag directory to create (must not exist)")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="record only these topics")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    p.add_argument("--storage", default="mcap", choices=("mcap", "sqlite3"), help="default mcap")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Record until the duration passes or SIGINT/SIGTERM; print what was recorded."""
    if args.duration is not None and not args.duration > 0:
        print(f"hierplan record: --duration must be > 0, got {args.duration}", file=sys.stderr)
        return EXIT_INVALID
    try:
        writer = BagWriter(args.out, storage=args.storage)
    except BagError as exc:
        print(f"hierplan record: {exc}", file=sys.stderr)
        return EXIT_INVALID
    from hierplan.ros.bag import Recorder, ros_session

    stop = threading.Event()

    def on_signal(signum: int, frame: object) -> None:
        stop.set()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        with ros_session("hierplan_recorder") as ses:
            rec = Recorder(ses.node, writer, args.topics)
            print(f"recording into {args.out} (Ctrl-C to stop)", flush=True)
            deadline = None if args.duration is None else time.monotonic() + args.duration
            while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
                ses.executor.spin_once(timeout_sec=0.05)
            rec.close()
    finally:
        writer.close()
        for s, h in old.items():
            signal.signal(s, h)
    for topic in sorted(writer.counts):
        print(f"  {topic}: {writer.counts[topic]} messages")
    print(f"wrote {args.out}")
    return EXIT_OK
