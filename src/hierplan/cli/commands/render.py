"""``hierplan render WORLD.yaml [--pose X Y THETA] --out IMAGE.png``: draw the overhead view."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from hierplan.cli import EXIT_INVALID, EXIT_OK
from hierplan.vision import (
    MarkerSpec,
    Renderer,
    RenderOptions,
    VisionError,
    default_calibration,
    load_calibration,
    save_calibration,
)
from hierplan.world import BUNDLED_WORLDS, load_world


def register(sub: Any) -> None:
    """Add the ``render`` subcommand."""
    p: argparse.ArgumentParser = sub.add_parser(
        "render",
        help="render the overhead camera's view of a world with the robot at a pose",
        description=(
            "Render what the overhead camera sees: the field of WORLD (a file or a bundled name: "
            + ", ".join(BUNDLED_WORLDS)
            + ") with the robot at --pose (omit it for an empty field). Without --calibration "
            "the simulated camera looks straight down (or tilted, --perspective) and "
            "--write-calibration saves that calibration for 'hierplan localise'."
        ),
    )
    p.add_argument("world", help="world file, or the name of a bundled world")
    p.add_argument(
        "--pose", nargs=3, type=float, metavar=("X", "Y", "THETA"), help="robot pose (m, m, rad)"
    )
    p.add_argument("--calibration", help="calibration YAML (default: the simulated camera's)")
    p.add_argument("--out", required=True, help="output image (PNG, JPEG, ...)")
    p.add_argument("--write-calibration", metavar="CALIB", help="also write the calibration used")
    p.add_argument("--width", type=int, default=320, help="image width (px, default 320)")
    p.add_argument("--height", type=int, default=240, help="image height (px, default 240)")
    p.add_argument("--perspective", type=float, default=0.0, help="camera tilt in [0, 0.6]")
    p.add_argument("--noise", type=float, default=0.0, help="noise std (grey levels)")
    p.add_argument("--blur", type=float, default=0.0, help="blur std (px)")
    p.add_argument("--lighting", type=float, default=0.0, help="lighting gradient in [0, 1)")
    p.add_argument("--seed", type=int, default=0, help="noise seed")
    p.add_argument("--marker-diameter", type=float, default=0.06, help="disc diameter (m)")
    p.add_argument("--marker-spacing", type=float, default=0.08, help="disc centre distance (m)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Render and write the image; exit 2 on any invalid input."""
    world = load_world(args.world)
    try:
        if args.calibration:
            cal = load_calibration(args.calibration)
        else:
            cal = default_calibration(world.field_size, args.width, args.height, args.perspective)
        opts = RenderOptions(noise=args.noise, blur=args.blur, lighting=args.lighting)
        markers = MarkerSpec(diameter=args.marker_diameter, spacing=args.marker_spacing)
        img = Renderer(world, cal, opts, markers).render(
            args.pose, np.random.default_rng(args.seed)
        )
    except VisionError as exc:
        print(f"render: {exc}", file=sys.stderr)
        return EXIT_INVALID
    out = Path(args.out)
    ok, buf = cv2.imencode(out.suffix or ".png", img)
    if not ok:
        print(f"render: cannot encode an image of type {out.suffix!r}", file=sys.stderr)
        return EXIT_INVALID
    try:
        out.write_bytes(buf.tobytes())
        if args.write_calibration:
            save_calibration(cal, args.write_calibration)
    except OSError as exc:
        print(f"render: cannot write: {exc}", file=sys.stderr)
        return EXIT_INVALID
    print(f"wrote {out} ({cal.image_size[0]} x {cal.image_size[1]})")
    return EXIT_OK
