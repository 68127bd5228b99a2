"""Known-map global planner: time per stage against obstacle count, path length vs optimum.

Run: ``.venv/bin/python -m bench.bench_global [--quick]``. Prints Markdown tables and writes
``out/bench/global.json``.

1. Time per stage (C-space, triangulation, search, feasible sets, total), CPU time of the
   planning thread and wall clock, median over worlds and repeats, for the paper's six-obstacle
   map and random worlds of 25, 100, 400 and 1000 convex obstacles (the field growing with the
   count so the obstacle density stays the paper's): a cold plan (nothing cached) and a replan
   on the same map with a new start and goal (the C-space and mesh come from the cache).
2. Path length divided by the visibility-graph optimum (computed on the same C-space, so it is
   the true shortest path the planner could have found) for ``centroid`` and ``funnel`` over
   random worlds of 4-12 obstacles on the paper's field: median, 95th percentile and maximum.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np

from hierplan.geometry import ConvexPolygon
from hierplan.planning import plan_known
from hierplan.world import World, load_world
from test.core.planning.visibility import visibility_shortest_path

REPO = Path(__file__).resolve().parent.parent
OUT = REPO / "out" / "bench" / "global.json"
STAGES = ("cspace", "triangulation", "search", "feasible_sets", "total")
PAPER = load_world("paper_known")
#: Paper field area per obstacle (m^2): 12 ft x 8 ft holding six obstacles.
AREA_PER_OBSTACLE = PAPER.width * PAPER.height / 6.0


def random_world(
    n: int, rng: np.random.Generator, field: tuple[float, float] | None = None
) -> World:
    """``n`` random convex obstacles (4-6 vertices, 0.12-0.25 m across-radius), not overlapping
    each other's grown footprints too much, start at the lower-left, goal at the upper-right."""
    if field is None:
        side = math.sqrt(n * AREA_PER_OBSTACLE / 1.5)
        field = (1.5**0.5 * side, side / 1.5**0.5)
    w, h = field
    robot = PAPER.robot
    start = (0.25, 0.25, 0.0)
    goal = (w - 0.25, h - 0.25)
    centres: list[np.ndarray] = []
    radii: list[float] = []
    obstacles: list[ConvexPolygon] = []
    tries = 0
    while len(obstacles) < n and tries < 200 * n:
        tries += 1
        c = rng.uniform([0.3, 0.3], [w - 0.3, h - 0.3])
        r = float(rng.uniform(0.12, 0.25))
        if min(np.hypot(*(c - start[:2])), np.hypot(*(c - goal))) < r + robot.radius + 0.05:
            continue
        if centres:
            d = np.hypot(*(np.asarray(centres) - c).T)
            if np.any(d < np.asarray(radii) + r + 0.02):
                continue
        k = int(rng.integers(4, 7))
        ang = np.sort(rng.uniform(0, 2 * np.pi, k))
        ang = ang[0] + np.cumsum(np.concatenate([[0], np.maximum(np.diff(ang), 0.4)]))
        if ang[-1] - ang[0] > 2 * np.pi - 0.4:
            ang = np.linspace(0, 2 * np.pi, k, endpoint=False) + ang[0]
        v = c + r * np.column_stack([np.cos(ang), np.sin(ang)])
        obstacles.append(ConvexPolygon.from_vertices(v))
        centres.append(c)
        radii.append(r)
    return World(
        field_size=(float(w), float(h)),
        robot=robot,
        start=start,
        goal=goal,
        obstacles=tuple(obstacles),
        name=f"random-{n}",
        obstacle_ids=tuple(range(len(obstacles))),
    )


def _swapped(world: World) -> World:
    """The same map with start and goal exchanged: a replan the mesh cache serves."""
    return dataclasses.replace(
        world,
        start=(float(world.goal[0]), float(world.goal[1]), 0.0),
        goal=(float(world.start[0]), float(world.start[1])),
    )


def time_stages(worlds: list[World], repeats: int) -> dict[str, Any]:
    """Per stage, median wall and CPU time (ms) over worlds x repeats (funnel method, default
    inflated sets), for a cold plan (no cache: every stage runs) and for a replan on the same
    map with a new start and goal (C-space and mesh from the cache); plus sizes."""
    cold: dict[str, dict[str, list[float]]] = {
        "wall": {k: [] for k in STAGES},
        "cpu": {k: [] for k in STAGES},
    }
    replan: dict[str, dict[str, list[float]]] = {
        "wall": {k: [] for k in STAGES},
        "cpu": {k: [] for k in STAGES},
    }
    tris: list[int] = []
    statuses: list[str] = []
    sets: list[int] = []
    for world in worlds:
        other = _swapped(world)
        plan_known(world, cache=False)  # warm up (imports, allocator)
        plan_known(world)  # the map into the cache
        for _ in range(repeats):
            plan = plan_known(world, cache=False)
            for k in STAGES:
                cold["wall"][k].append(plan.timing_ms[k])
                cold["cpu"][k].append(plan.cpu_ms[k])
            again = plan_known(other)
            for k in STAGES:
                replan["wall"][k].append(again.timing_ms[k])
                replan["cpu"][k].append(again.cpu_ms[k])
            statuses += [plan.status, again.status]
        tris.append(len(plan.triangulation) if plan.triangulation is not None else 0)
        sets.append(len(plan.feasible_sets))

    def med(d: dict[str, dict[str, list[float]]]) -> dict[str, dict[str, float]]:
        return {c: {k: statistics.median(v) for k, v in d[c].items()} for c in d}

    out: dict[str, Any] = {"cold": med(cold), "replan": med(replan)}
    out["cold"]["cpu_min_total"] = float(min(cold["cpu"]["total"]))
    out["cold"]["cpu_p95_total"] = float(np.percentile(cold["cpu"]["total"], 95))
    out["cold"]["wall_p95_total"] = float(np.percentile(cold["wall"]["total"], 95))
    out["samples"] = len(cold["cpu"]["total"])
    out["triangles"] = int(statistics.median(tris))
    out["sets"] = int(statistics.median(sets))
    out["statuses"] = sorted(set(statuses))
    out["obstacles"] = len(worlds[0].obstacles)
    out["field"] = list(worlds[0].field_size)
    return out


def path_ratios(count: int, rng: np.random.Generator) -> dict[str, Any]:
    """Path length / visibility-graph optimum, per method, over ``count`` random worlds."""
    ratios: dict[str, list[float]] = {"funnel": [], "funnel-weighted": [], "centroid": []}
    skipped = 0
    for _ in range(count):
        world = random_world(int(rng.integers(4, 13)), rng, PAPER.field_size)
        # Random start and goal far apart, so paths are not trivial straight lines.
        for _ in range(50):
            s = rng.uniform([0.15, 0.15], [PAPER.width - 0.15, PAPER.height - 0.15])
            g = rng.uniform([0.15, 0.15], [PAPER.width - 0.15, PAPER.height - 0.15])
            if np.hypot(*(s - g)) < 1.5:
                continue
            cand = World(
                world.field_size,
                world.robot,
                (float(s[0]), float(s[1]), 0.0),
                (float(g[0]), float(g[1])),
                world.obstacles,
                obstacle_ids=world.obstacle_ids,
            )
            if not cand.collisions():
                world = cand
                break
        plans = {
            "funnel": plan_known(world, "funnel"),
            # The search large maps get by default (weighted A*, no certification).
            "funnel-weighted": plan_known(world, "funnel", certify=False),
            "centroid": plan_known(world, "centroid"),
        }
        if not all(p.ok for p in plans.values()):
            skipped += 1
            continue
        cs = plans["funnel"].cspace
        assert cs is not None
        best = visibility_shortest_path(cs.free, world.start[:2], world.goal)
        if not math.isfinite(best) or best <= 0:
            skipped += 1
            continue
        for m, p in plans.items():
            ratios[m].append(p.path_length / best)
    out: dict[str, Any] = {"worlds": len(ratios["funnel"]), "skipped": skipped}
    for m, r in ratios.items():
        a = np.asarray(r)
        out[m] = {
            "median": float(np.median(a)),
            "p95": float(np.percentile(a, 95)),
            "max": float(a.max()),
            "mean": float(a.mean()),
        }
    return out


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(prog="bench.bench_global", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer worlds and repeats")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    sizes = (
        {6: 1, 25: 3, 100: 3, 400: 2, 1000: 2}
        if not args.quick
        else {6: 1, 25: 2, 100: 1, 400: 1, 1000: 1}
    )
    repeats = (
        {6: 300, 25: 30, 100: 10, 400: 5, 1000: 5}
        if not args.quick
        else {6: 10, 25: 3, 100: 2, 400: 1, 1000: 1}
    )
    rows = []
    for n, count in sizes.items():
        worlds = [PAPER] if n == 6 else [random_world(n, rng) for _ in range(count)]
        res = time_stages(worlds, repeats[n])
        res["world"] = "paper_known" if n == 6 else f"random x{count}"
        rows.append(res)
    ratio = path_ratios(20 if args.quick else 60, rng)

    stage_names = ("cspace", "triangulation", "search", "feasible_sets")
    print(
        "Cold plan (no cache), CPU / wall ms, median; the machine was shared, so wall times"
        " include waiting for a core:\n"
    )
    print(
        "| obstacles | world | triangles | sets | C-space | triangulation | search |"
        " feasible sets | **total CPU** | total wall | CPU p95 | CPU min |"
    )
    print("|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        c, w = r["cold"]["cpu"], r["cold"]["wall"]
        cells = " | ".join(f"{c[k]:.2f} / {w[k]:.2f}" for k in stage_names)
        print(
            f"| {r['obstacles']} | {r['world']} | {r['triangles']} | {r['sets']} | {cells} | "
            f"**{c['total']:.2f}** | {w['total']:.2f} | {r['cold']['cpu_p95_total']:.2f} | "
            f"{r['cold']['cpu_min_total']:.2f} |"
        )
    print("\nReplan on the same map, start and goal exchanged (C-space and mesh cached):\n")
    print(
        "| obstacles | C-space | triangulation | search | feasible sets | **total CPU** |"
        " total wall |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        c, w = r["replan"]["cpu"], r["replan"]["wall"]
        cells = " | ".join(f"{c[k]:.2f} / {w[k]:.2f}" for k in stage_names)
        print(f"| {r['obstacles']} | {cells} | **{c['total']:.2f}** | {w['total']:.2f} |")
    print()
    print(
        f"Path length / visibility-graph optimum over {ratio['worlds']} random worlds "
        f"({ratio['skipped']} skipped: unreachable or trivial):\n"
    )
    print("| method | median | p95 | max | mean |")
    print("|---|---:|---:|---:|---:|")
    for m in ("centroid", "funnel", "funnel-weighted"):
        q = ratio[m]
        print(f"| {m} | {q['median']:.4f} | {q['p95']:.4f} | {q['max']:.4f} | {q['mean']:.4f} |")
    result = {
        "machine": {
            "python": platform.python_version(),
            "cpus": os.cpu_count(),
            "load_avg": list(os.getloadavg()),
        },
        "quick": args.quick,
        "seed": args.seed,
        "stages": rows,
        "path_ratio": ratio,
        "targets": {
            "paper_total_ms": 2.0,
            "n1000_total_ms": 200.0,
            "funnel_median_ratio": 1.02,
            "funnel_p95_ratio": 1.10,
        },
        "time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=1) + "\n")
    print(
        f"\nwrote {OUT.relative_to(REPO)} (load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cpus)"
    )


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])
