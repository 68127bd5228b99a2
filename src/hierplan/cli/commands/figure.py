"""``hierplan figure KIND ...``: draw pictures of the planner's output (PNG, via matplotlib).

``hierplan figure plan WORLD.yaml --out plan.png`` draws, in one picture, the obstacles, their
grown C-space outlines, the free-space triangulation, the channel, the convex feasible sets and
the path (the paper's Figs. 2, 3 and 8).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from hierplan.cli import EXIT_INVALID
from hierplan.cli.commands.plan import exit_code
from hierplan.planning import METHODS, GlobalPlan, plan_known
from hierplan.world import World, WorldError, load_world

__all__ = ["draw_plan", "register", "run_plan"]


def register(sub: Any) -> None:
    """Add the ``figure`` subcommand and its kinds."""
    p: argparse.ArgumentParser = sub.add_parser(
        "figure",
        help="draw figures (PNG) of planner results",
        description="Draw figures of hierplan's planners as PNG files.",
    )
    kinds = p.add_subparsers(dest="kind", metavar="KIND", required=True)
    pp = kinds.add_parser(
        "plan",
        help="obstacles, C-space, triangles, channel, feasible sets and path on a known map",
        description=(
            "Plan on a known map and draw the obstacles, the grown obstacles, the triangulation, "
            "the channel, the feasible sets and the path. Exit codes as for 'hierplan plan'; the "
            "picture is drawn for unreachable worlds too (without a path)."
        ),
    )
    pp.add_argument("world", help="world file, or the name of a bundled world")
    pp.add_argument("--out", required=True, help="PNG file to write")
    pp.add_argument("--method", choices=METHODS, default="funnel", help="channel search")
    pp.add_argument("--dpi", type=int, default=150, help="resolution (dots per inch)")
    pp.set_defaults(func=run_plan)


def draw_plan(world: World, plan: GlobalPlan, out: Path, dpi: int = 150) -> None:
    """Write a PNG of ``plan`` on ``world`` to ``out``.

    Raises:
        OSError: ``out`` cannot be written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection
    from matplotlib.patches import Circle, Polygon

    w, h = world.field_size
    fig, ax = plt.subplots(figsize=(10, 10 * h / w + 0.8))
    ax.add_patch(Polygon([(0, 0), (w, 0), (w, h), (0, h)], fill=False, ec="black", lw=1.5))
    cs, tri = plan.cspace, plan.triangulation
    if cs is not None and not cs.shrunk_field.is_empty:
        ax.add_patch(
            Polygon(list(cs.shrunk_field.exterior.coords), fill=False, ec="0.5", ls=":", lw=1)
        )
    if tri is not None and len(tri):
        ax.add_collection(
            PolyCollection(
                list(tri.points[tri.triangles]),
                facecolors="none",
                edgecolors="0.75",
                linewidths=0.4,
            )
        )
        if plan.channel:
            ax.add_collection(
                PolyCollection(
                    list(tri.points[tri.triangles[plan.channel]]),
                    facecolors="#ffe9a8",
                    edgecolors="#d9a400",
                    linewidths=0.6,
                    alpha=0.7,
                    label="channel",
                )
            )
    cmap = plt.get_cmap("tab10")
    for i, s in enumerate(plan.feasible_sets):
        ax.add_patch(
            Polygon(
                s.vertices,
                closed=True,
                fill=True,
                fc=(*cmap(i % 10)[:3], 0.12),
                ec=cmap(i % 10),
                lw=1.4,
                label="feasible sets" if i == 0 else None,
            )
        )
    if cs is not None:
        for i, g in enumerate(cs.grown):
            ax.add_patch(
                Polygon(
                    g, fill=False, ec="#c0392b", ls="--", lw=1, label="grown" if i == 0 else None
                )
            )
    for i, o in enumerate(world.outlines):
        ax.add_patch(
            Polygon(o.vertices, fc="#555555", ec="black", label="obstacles" if i == 0 else None)
        )
    if plan.waypoints.shape[0] >= 2:
        ax.plot(*plan.waypoints.T, "-o", color="#1f4fd1", lw=2, ms=4, label="path")
    sx, sy, _ = world.start
    ax.add_patch(Circle((sx, sy), world.robot.radius, fc="none", ec="green", lw=1.5))
    ax.plot([sx], [sy], "g^", ms=9, label="start")
    ax.plot([world.goal[0]], [world.goal[1]], "r*", ms=13, label="goal")
    ax.set_xlim(-0.02 * w, 1.02 * w)
    ax.set_ylim(-0.02 * h, 1.02 * h)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    title = f"{world.name}: {plan.method}, {plan.status}"
    if plan.ok:
        title += (
            f", path {plan.path_length:.3f} m, {len(plan.feasible_sets)} sets, "
            f"{plan.timing_ms['total']:.1f} ms"
        )
    ax.set_title(title)
    ax.legend(loc="upper left", fontsize=8, framealpha=0.85)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi, bbox_inches="tight")
    plt.close(fig)


def run_plan(args: argparse.Namespace) -> int:
    """Plan on ``args.world`` and draw it to ``args.out``."""
    try:
        world = load_world(args.world)
    except WorldError as exc:
        print(f"invalid world: {exc}", file=sys.stderr)
        return EXIT_INVALID
    if args.dpi < 10 or args.dpi > 1200:
        print(f"--dpi must be in [10, 1200], got {args.dpi}", file=sys.stderr)
        return EXIT_INVALID
    plan = plan_known(world, method=args.method)
    out = Path(args.out)
    try:
        draw_plan(world, plan, out, args.dpi)
    except OSError as exc:
        print(f"cannot write {out}: {exc}", file=sys.stderr)
        return EXIT_INVALID
    if not plan.ok:
        print(f"{plan.status}: {plan.message}", file=sys.stderr)
    print(f"wrote {out}")
    return exit_code(plan)
