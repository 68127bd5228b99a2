"""``hierplan localise IMAGE.png --calibration CALIB.yaml [--json OUT]``: find robot and obstacles."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from hierplan.cli import EXIT_INVALID, EXIT_NO_ANSWER, EXIT_OK
from hierplan.vision import Localiser, MarkerSpec, VisionError, load_calibration, read_image


def register(sub: Any) -> None:
    """Add the ``localise`` subcommand."""
    p: argparse.ArgumentParser = sub.add_parser(
        "localise",
        help="find the robot's pose and the obstacles in an overhead camera image",
        description=(
            'Locate the robot and the obstacles in IMAGE and print {"robot": {"x", "y", '
            '"theta"} or null, "obstacles": [[[x, y], ...], ...]} (metres, radians, frame map). '
            "Exit 0 when the robot was found, 1 when it is not in view (robot null), 2 for an "
            "unreadable image or calibration."
        ),
    )
    p.add_argument("image", help="image file (BGR colour, the calibration's size)")
    p.add_argument("--calibration", required=True, help="calibration YAML")
    p.add_argument("--json", metavar="OUT", help="also write the result to this file")
    p.add_argument("--marker-diameter", type=float, default=0.06, help="disc diameter (m)")
    p.add_argument("--marker-spacing", type=float, default=0.08, help="disc centre distance (m)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Localise and print the JSON result."""
    try:
        cal = load_calibration(args.calibration)
        markers = MarkerSpec(diameter=args.marker_diameter, spacing=args.marker_spacing)
        result = Localiser(cal, markers).process(read_image(args.image))
    except VisionError as exc:
        print(f"localise: {exc}", file=sys.stderr)
        return EXIT_INVALID
    text = json.dumps(result.to_json(), indent=2)
    print(text)
    if args.json:
        try:
            Path(args.json).write_text(text + "\n")
        except OSError as exc:
            print(f"localise: cannot write {args.json}: {exc}", file=sys.stderr)
            return EXIT_INVALID
    if result.robot is None:
        print(f"localise: no robot: {result.reason}", file=sys.stderr)
        return EXIT_NO_ANSWER
    return EXIT_OK
