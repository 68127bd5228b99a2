"""Benchmark of the overhead-camera localiser (issue 7, paper Sec. IV.B).

- Speed: frames per second of the localiser core on 320 x 240 rendered frames (target
  >= 1000/s for the full job: robot + obstacles on every frame), wall clock and this process's
  CPU time, median of seven runs; single frames (each searched whole, obstacles measured from
  scratch) and a stream (tracking, as the node runs: obstacle outlines reused while the dark
  mask is unchanged, and also with reuse off).
- Accuracy over rendered noisy frames at random obstacle-free poses: position error p95
  (target <= 1 cm), heading error p95 (<= 3 deg), obstacle intersection-over-union (for
  information: the outlines are grown to contain the obstacles, issue 13), for the
  paper-sized markers under two conditions and for a sweep of marker sizes.
- Conservative outlines (issue 13) on harder scenes drawn from fresh seeds (``--seed``):
  sharp-cornered triangles, thin 4-6 cm bars, touching pairs, random convex polygons, and
  concave Ls and Us of 4-6 cm bars; blur 0.7-1.0, noise 2-4, lighting gradient 0.2,
  perspective up to 0.1; the robot at a random free pose or touching an obstacle. At the
  paper's field (1.17 cm/px) and a 7.5 m one (2.4 cm/px): how far a true vertex lies
  outside the published outline (targets p99 <= 5 mm, max <= 1 cm) and outside it grown by
  ``outline_bound``, the over-approximation (one-sided Hausdorff distance of each published
  piece from the obstacles it touches, also grown by the bound; target <= 1.5 cm), Us whose
  mouth an outline closes, obstacles >= 3 px wide missed (target 0), robot errors, frames/s
  (``--figure PATH``: a PNG of outlines over one such frame).

``python -m bench.bench_vision [--frames N] [--seconds S]``; prints a Markdown table and
writes ``out/bench/vision.json``. The machine may be shared: the CPU-time numbers are the
steadier ones; the wall-clock numbers include waiting for a core.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np
from shapely.geometry import Point, Polygon
from shapely.ops import unary_union

from hierplan.sim.worlds import min_width
from hierplan.vision import (
    Localiser,
    MarkerSpec,
    ObstacleDetector,
    Renderer,
    RenderOptions,
    default_calibration,
)
from hierplan.world import World, load_world, parse_world

OUT = Path(__file__).resolve().parents[1] / "out" / "bench" / "vision.json"

CONDITIONS: dict[str, tuple[RenderOptions, float]] = {
    "sim default (noise 2, blur 0.7)": (RenderOptions(noise=2.0, blur=0.7), 0.0),
    "hard (noise 6, blur 1.0, light +-30 %, tilt 0.25)": (
        RenderOptions(noise=6.0, blur=1.0, lighting=0.3),
        0.25,
    ),
}


def _free_poses(
    world: World, n: int, seed: int, clearance: float = 0.12
) -> list[tuple[float, ...]]:
    rng = np.random.default_rng(seed)
    out: list[tuple[float, ...]] = []
    while len(out) < n:
        x = rng.uniform(clearance, world.width - clearance)
        y = rng.uniform(clearance, world.height - clearance)
        if all(-p.margin((x, y)) > clearance for p in world.obstacles):
            out.append((x, y, rng.uniform(-math.pi, math.pi)))
    return out


def _speed(
    loc: Localiser, frames: list[Any], seconds: float, obstacles_every: int
) -> dict[str, float]:
    """Frames per second over seven equal runs (median): wall clock and process CPU time, and
    the median CPU time per frame (ms). Obstacles are detected on every
    ``obstacles_every``-th frame (0: never)."""
    walls, cpus = [], []
    for _ in range(7):
        n, t0, c0 = 0, time.perf_counter(), time.process_time()
        while time.perf_counter() - t0 < seconds / 7:
            for f in frames:
                n += 1
                loc.process(f, with_obstacles=obstacles_every > 0 and n % obstacles_every == 0)
        walls.append(n / (time.perf_counter() - t0))
        cpus.append(n / max(time.process_time() - c0, 1e-9))
    cpu = float(np.median(cpus))
    return {
        "fps_wall": float(np.median(walls)),
        "fps_cpu": cpu,
        "cpu_ms_per_frame": 1000.0 / cpu,
        "fps_wall_best": float(np.max(walls)),
        "obstacles_measured": loc.obstacles.measured,
        "obstacles_reused": loc.obstacles.reused,
    }


def _accuracy(
    world: World,
    opts: RenderOptions,
    tilt: float,
    markers: MarkerSpec,
    n: int,
    iou_every: int,
    track: bool = False,
) -> dict[str, Any]:
    cal = default_calibration(world.field_size, tilt=tilt)
    render = Renderer(world, cal, opts, markers)
    loc = Localiser(cal, markers, track=track)
    rng = np.random.default_rng(2026)
    truth = [Polygon(p.vertices) for p in world.obstacles]
    pos, head, ious = [], [], []
    nees: list[Any] = []  # error^2 / reported variance, per frame, for x, y, theta
    missed = wrong = 0
    for k, pose in enumerate(_free_poses(world, n, seed=17)):
        res = loc.process(render.render(pose, rng), with_obstacles=k % iou_every == 0)
        if res.robot is None:
            missed += 1
        else:
            e = math.hypot(res.robot.x - pose[0], res.robot.y - pose[1])
            h = abs((res.robot.theta - pose[2] + math.pi) % (2 * math.pi) - math.pi)
            pos.append(e)
            head.append(h)
            signed_h = (res.robot.theta - pose[2] + math.pi) % (2 * math.pi) - math.pi
            err = np.array([res.robot.x - pose[0], res.robot.y - pose[1], signed_h])
            nees.append(err**2 / np.diag(res.robot.covariance))
            wrong += int(e > 0.03 or h > math.radians(10))
        if k % iou_every == 0:
            found = [Polygon(p.vertices) for p in res.obstacles]
            for t in truth:
                ious.append(
                    max((t.intersection(f).area / t.union(f).area for f in found), default=0.0)
                )
    return {
        "frames": n,
        "not_found": missed,
        "wrong_over_3cm_or_10deg": wrong,
        "position_p95_cm": float(np.percentile(pos, 95) * 100) if pos else math.nan,
        "position_max_cm": float(np.max(pos) * 100) if pos else math.nan,
        "heading_p95_deg": math.degrees(float(np.percentile(head, 95))) if head else math.nan,
        "heading_max_deg": math.degrees(float(np.max(head))) if head else math.nan,
        "iou_mean": float(np.mean(ious)),
        "iou_min": float(np.min(ious)),
        "iou_frames": len(ious) // len(truth),
        "obstacles_measured": loc.obstacles.measured,
        "obstacles_reused": loc.obstacles.reused,
        # 1 for a covariance that matches the error (bias included); < 1 conservative.
        "mean_error2_over_variance_x_y_theta": [float(v) for v in np.mean(nees, axis=0)]
        if nees
        else [],
    }


def _rot(pts: Any, phi: float) -> Any:
    c, s = math.cos(phi), math.sin(phi)
    return np.asarray(pts) @ np.array([[c, s], [-s, c]])


def _hard_obstacles(rng: np.random.Generator) -> tuple[str, list[Any]]:
    """One cell's obstacle (centred on the origin, m) and its kind: a sharp triangle, a thin
    bar, a touching pair, a random convex polygon, an L or a U (the concave ones as touching
    convex parts, 4-6 cm thick)."""
    kind = int(rng.integers(6))
    if kind == 0:  # triangle with its smallest angle 20-60 degrees
        a = math.radians(rng.uniform(20, 60))
        b = math.radians(rng.uniform(math.degrees(a), (180 - math.degrees(a)) / 1.0 - 10))
        size = rng.uniform(0.1, 0.25)
        c = math.pi - a - b
        if c < a:
            b, c = c, b
        c = math.pi - a - b
        l0 = size * math.sin(b) / math.sin(c)
        tri = np.array([[0.0, 0.0], [size, 0.0], [l0 * math.cos(a), l0 * math.sin(a)]])
        return "triangle", [_rot(tri - tri.mean(axis=0), rng.uniform(0, 2 * math.pi))]
    if kind == 1:  # thin bar 4-6 cm wide
        w, ln = rng.uniform(0.04, 0.06), rng.uniform(0.1, 0.3)
        bar = np.array([[-ln, -w], [ln, -w], [ln, w], [-ln, w]]) / 2
        return "bar", [_rot(bar, rng.uniform(0, math.pi))]
    if kind == 2:  # two quadrilaterals sharing part of an edge
        w1, w2, h = rng.uniform(0.06, 0.15), rng.uniform(0.06, 0.15), rng.uniform(0.08, 0.2)
        left = np.array([[-w1, -h / 2], [0, -h / 2], [0, h / 2], [-w1, h / 2 * 0.6]])
        right = np.array([[0, -h / 3], [w2, -h / 2], [w2, h / 2], [0, h / 2]])
        phi = rng.uniform(0, 2 * math.pi)
        return "touching", [_rot(left, phi), _rot(right, phi)]
    if kind in (4, 5):  # an L or a U of bars t thick
        t, a, b = rng.uniform(0.04, 0.06), rng.uniform(0.12, 0.25), rng.uniform(0.12, 0.25)
        phi = rng.uniform(0, 2 * math.pi)

        def box(x0: float, y0: float, x1: float, y1: float) -> Any:
            return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]) - [a / 2, b / 2]

        if kind == 4:
            parts = [box(0, 0, a, t), box(0, t, t, b)]
        else:
            parts = [box(0, 0, a, t), box(0, t, t, b), box(a - t, t, a, b)]
        return ("L" if kind == 4 else "U"), [_rot(q, phi) for q in parts]
    k = int(rng.integers(5, 9))
    ang = np.sort(rng.uniform(0, 2 * math.pi, k))
    r = rng.uniform(0.05, 0.12)
    pts = np.column_stack([np.cos(ang), rng.uniform(0.5, 1.0) * np.sin(ang)]) * r
    hull = Polygon(pts).convex_hull
    return "convex", [np.asarray(hull.exterior.coords)[:-1]]


def _smallest_angle(vertices: Any) -> float:
    """The smallest interior angle (deg) of a convex polygon."""
    v = np.asarray(vertices, dtype=np.float64)
    a, b = np.roll(v, 1, axis=0) - v, np.roll(v, -1, axis=0) - v
    cos = (a * b).sum(axis=1) / (np.hypot(*a.T) * np.hypot(*b.T))
    return float(np.degrees(np.arccos(np.clip(cos, -1, 1))).min())


def _hard_scene(
    field_w: float, rng: np.random.Generator
) -> tuple[World, tuple[float, ...], list[tuple[str, list[int]]]]:
    """A field of ``field_w`` x 2/3 of it (m) with one obstacle group per 0.6 m cell, a
    robot pose: free (two frames in three) or touching the nearest obstacle, and the groups
    (kind, indices of its parts among the world's obstacles)."""
    fw, fh = field_w, field_w * 2 / 3
    nx, ny = int(fw / 0.6), int(fh / 0.6)
    obstacles: list[list[list[float]]] = []
    groups: list[tuple[str, list[int]]] = []
    for i in range(nx):
        for j in range(ny):
            if rng.random() < 0.3:
                continue
            centre = np.array([(i + 0.5) * fw / nx, (j + 0.5) * fh / ny])
            centre += rng.uniform(-0.08, 0.08, 2)
            kind, parts = _hard_obstacles(rng)
            groups.append((kind, list(range(len(obstacles), len(obstacles) + len(parts)))))
            obstacles += [(g + centre).tolist() for g in parts]
    polys = [Polygon(o) for o in obstacles]
    while True:
        x, y = rng.uniform(0.15, fw - 0.15), rng.uniform(0.15, fh - 0.15)
        d = min((p.distance(Point(x, y)) for p in polys), default=9.0)
        if d > 0.095:
            break
    if rng.random() < 1 / 3 and polys:  # move the robot until it touches the nearest one
        near = min(polys, key=lambda p: p.distance(Point(x, y)))
        q = near.exterior.interpolate(near.exterior.project(Point(x, y)))
        v = np.array([x - q.x, y - q.y])
        v /= max(float(np.hypot(*v)), 1e-9)
        cx, cy = q.x + 0.0905 * v[0], q.y + 0.0905 * v[1]
        if min(p.distance(Point(cx, cy)) for p in polys) > 0.09 and 0.1 < cx < fw - 0.1:
            x, y = cx, cy
    return _world(fw, fh, obstacles), (x, y, rng.uniform(-math.pi, math.pi)), groups


def _world(fw: float, fh: float, obstacles: list[list[list[float]]]) -> World:
    return parse_world(
        {
            "field": [fw, fh],
            "start": [0.2, 0.2, 0.0],
            "goal": [fw - 0.2, fh - 0.2],
            "obstacles": obstacles,
        }
    )


def _outlines(field_w: float, scenes: int, seed: int) -> dict[str, Any]:
    """The conservative-outline measures over ``scenes`` fresh scenes (see the docstring)."""
    rng = np.random.default_rng(seed)
    outside, over, pos, head = [], [], [], []
    by_angle: dict[str, list[float]] = {"< 30": [], "30-40": [], ">= 40": []}
    by_kind: dict[str, list[float]] = {}
    missed = small_missed = small = counted = not_found = 0
    mouths = closed = 0
    bounds, pieces_per = [], []
    for _ in range(scenes):
        world, pose, groups = _hard_scene(field_w, rng)
        cal = default_calibration(world.field_size, 320, 240, float(rng.uniform(0, 0.1)))
        opts = RenderOptions(
            noise=float(rng.uniform(2, 4)),
            blur=float(rng.uniform(0.7, 1.0)),
            lighting=0.2,
            lighting_angle=float(rng.uniform(-math.pi, math.pi)),
        )
        img = Renderer(world, cal, opts).render(pose, rng)
        loc = Localiser(cal)
        res = loc.process(img)
        bound = loc.obstacles.outline_bound
        bounds.append(bound)
        if res.robot is None:
            not_found += 1
        else:
            pos.append(math.hypot(res.robot.x - pose[0], res.robot.y - pose[1]))
            head.append(abs((res.robot.theta - pose[2] + math.pi) % (2 * math.pi) - math.pi))
        found = [Polygon(p.vertices) for p in res.obstacles]
        truth = [Polygon(p.vertices) for p in world.obstacles]
        for g in set(res.groups):
            pieces_per.append(res.groups.count(g))
        for kind, idx in groups:
            parts = [world.obstacles[i] for i in idx]
            wide = all(min_width(cal.world_to_pixel(t.vertices)) >= 3.0 for t in parts)
            if not any(f.intersects(truth[i]) for f in found for i in idx):
                if wide:
                    missed += 1
                else:
                    small_missed += 1
                continue
            if not wide:
                small += 1
                continue
            counted += 1
            out = max(-max(p.margin(v) for p in res.obstacles) for t in parts for v in t.vertices)
            outside.append(out)
            by_kind.setdefault(kind, []).append(out)
            if kind in ("triangle", "bar", "convex"):
                angle = _smallest_angle(parts[0].vertices)
                by_angle["< 30" if angle < 30 else "30-40" if angle < 40 else ">= 40"].append(out)
            if kind == "U":
                arms = [Polygon(world.obstacles[i].vertices) for i in idx[1:]]
                gap = arms[0].distance(arms[1])
                if gap >= 3.0 * loc.obstacles.metres_per_px[0] + 2 * bound:
                    mouths += 1
                    c = (np.asarray(arms[0].centroid.coords[0]) + arms[1].centroid.coords[0]) / 2
                    closed += int(any(p.margin(c) > -bound for p in res.obstacles))
        for f in found:
            held = [tp for tp in truth if f.intersects(tp)]
            if held:
                u = unary_union(held)
                over.append(max(u.distance(Point(x, y)) for x, y in f.exterior.coords))
    # Speed on these frames: single frames (from scratch) and as the node runs (a stream of
    # one scene with the robot driving, outlines reused while the dark mask is unchanged).
    world, pose, _ = _hard_scene(field_w, rng)
    cal = default_calibration(world.field_size, 320, 240, 0.1)
    render = Renderer(world, cal, RenderOptions(noise=3.0, blur=0.85, lighting=0.2))
    stream = [
        render.render((pose[0] + 0.003 * k, pose[1], pose[2] + 0.01 * k), rng) for k in range(30)
    ]
    o = np.array(outside) * 1000
    h = np.array(over) * 1000
    b = float(np.mean(bounds) * 1000)
    return {
        "scenes": scenes,
        "obstacles_wide": counted + missed,
        "obstacles_narrow_reported": small,
        "obstacles_narrow_missed": small_missed,
        "missed_wide": missed,
        "outline_bound_mm": b,
        "vertex_outside_mm": [float(np.percentile(o, q)) for q in (50, 95, 99)] + [float(o.max())],
        "vertex_outside_grown_by_bound_mm": [float(np.percentile(o - b, q)) for q in (99,)]
        + [float((o - b).max())],
        "vertex_outside_max_mm_by_smallest_angle_deg": {
            k: float(np.max(v) * 1000) if v else math.nan for k, v in by_angle.items()
        },
        "obstacles_by_smallest_angle_deg": {k: len(v) for k, v in by_angle.items()},
        "vertex_outside_max_mm_by_kind": {
            k: float(np.max(v) * 1000) for k, v in sorted(by_kind.items())
        },
        "obstacles_by_kind": {k: len(v) for k, v in sorted(by_kind.items())},
        "u_mouths_at_least_3px": mouths,
        "u_mouths_closed": closed,
        "pieces_per_obstacle_max": int(max(pieces_per, default=0)),
        "over_grown_by_bound_mm": [float(np.percentile(h + b, q)) for q in (50, 95, 99)]
        + [float((h + b).max())],
        "over_mm": [float(np.percentile(h, q)) for q in (50, 95, 99)] + [float(h.max())],
        "position_p95_cm": float(np.percentile(pos, 95) * 100),
        "heading_p95_deg": math.degrees(float(np.percentile(head, 95))),
        "robot_not_found": not_found,
        "fps_single": _speed(Localiser(cal), stream, 1.0, 1),
        "fps_stream": _speed(Localiser(cal, track=True), stream, 1.0, 1),
    }


def _print_outlines(outline: dict[str, dict[str, Any]]) -> None:
    print(
        "Conservative outlines on hard scenes (sharp triangles, thin 4-6 cm bars, touching "
        "pairs, Ls and Us; blur 0.7-1.0, noise 2-4, lighting 0.2, perspective <= 0.1), "
        "320 x 240:\n"
    )
    print("| measure | " + " | ".join(outline) + " | target |")
    print("|---|" + "---|" * len(outline) + "---|")

    def row(name: str, fmt: Any, target: str) -> None:
        print(f"| {name} | " + " | ".join(fmt(r) for r in outline.values()) + f" | {target} |")

    def q4(v: list[float]) -> str:
        return " / ".join(f"{x:.1f}" for x in v)

    row("scenes / obstacles >= 3 px wide", lambda r: f"{r['scenes']} / {r['obstacles_wide']}", "")
    row(
        "outline_bound (published in ObstacleArray), mm",
        lambda r: f"{r['outline_bound_mm']:.1f}",
        "",
    )
    row(
        "vertex outside the published outline p50 / p95 / p99 / max, mm",
        lambda r: q4(r["vertex_outside_mm"]),
        "p99 <= 5, max <= 10",
    )
    row(
        "vertex outside the outline grown by outline_bound p99 / max, mm",
        lambda r: q4(r["vertex_outside_grown_by_bound_mm"]),
        "<= 0",
    )
    row(
        "vertex outside max, mm, by smallest angle < 30 / 30-40 / >= 40 deg (count)",
        lambda r: " / ".join(
            f"{m:.1f} ({r['obstacles_by_smallest_angle_deg'][k]})"
            for k, m in r["vertex_outside_max_mm_by_smallest_angle_deg"].items()
        ),
        "",
    )
    row(
        "vertex outside max, mm, by kind (count)",
        lambda r: ", ".join(
            f"{k} {m:.1f} ({r['obstacles_by_kind'][k]})"
            for k, m in r["vertex_outside_max_mm_by_kind"].items()
        ),
        "",
    )
    row(
        "over-approximation of the published outline p50 / p95 / p99 / max, mm",
        lambda r: q4(r["over_mm"]),
        "<= 15",
    )
    row(
        "... of the outline grown by outline_bound p50 / p95 / p99 / max, mm",
        lambda r: q4(r["over_grown_by_bound_mm"]),
        "<= 15",
    )
    row(
        "U mouths (>= 3 px) closed by an outline / counted",
        lambda r: f"{r['u_mouths_closed']} / {r['u_mouths_at_least_3px']}",
        "0",
    )
    row("most convex pieces of one obstacle", lambda r: f"{r['pieces_per_obstacle_max']}", "")
    row("missed, >= 3 px wide", lambda r: f"{r['missed_wide']}", "0")
    row(
        "< 3 px wide: reported / missed",
        lambda r: f"{r['obstacles_narrow_reported']} / {r['obstacles_narrow_missed']}",
        "",
    )
    row(
        "robot position p95 cm / heading p95 deg (not found)",
        lambda r: (
            f"{r['position_p95_cm']:.2f} / {r['heading_p95_deg']:.2f} ({r['robot_not_found']})"
        ),
        "<= 1 / <= 3",
    )
    row(
        "Localiser.process frames/s CPU: single / stream (node path)",
        lambda r: f"{r['fps_single']['fps_cpu']:.0f} / {r['fps_stream']['fps_cpu']:.0f}",
        ">= 1000",
    )
    print()


def figure(path: Path, seed: int = 7) -> None:
    """Write a PNG of one hard scene at 1.17 cm/px (4x enlarged): the true obstacles in
    green, the published convex pieces in red, the pieces grown by ``outline_bound`` in
    orange (drawn as their offset polygons), the robot's estimated centre in blue."""
    import cv2

    rng = np.random.default_rng(seed)
    kinds: set[str] = set()
    while not {"U", "L", "triangle", "touching"} <= kinds:
        world, pose, groups = _hard_scene(3.6576, rng)
        kinds = {k for k, _ in groups}
    cal = default_calibration(world.field_size, 320, 240, 0.08)
    opts = RenderOptions(noise=3.0, blur=0.85, lighting=0.2, lighting_angle=1.0)
    img = Renderer(world, cal, opts).render(pose, rng)
    loc = Localiser(cal)
    res = loc.process(img)
    s = 4
    big = cv2.resize(img, (320 * s, 240 * s), interpolation=cv2.INTER_NEAREST)

    def draw(xy: Any, colour: tuple[int, int, int]) -> None:
        uv = (cal.world_to_pixel(np.asarray(xy)) + 0.5) * s * 16
        cv2.polylines(big, [np.round(uv).astype(np.int32)], True, colour, 1, cv2.LINE_AA, 4)

    bound = loc.obstacles.outline_bound
    for p in res.obstacles:
        grown = Polygon(p.vertices).buffer(bound, join_style="mitre")
        draw(np.asarray(grown.exterior.coords)[:-1], (0, 140, 255))
    for t in world.obstacles:
        draw(t.vertices, (0, 200, 0))
    for p in res.obstacles:
        draw(p.vertices, (0, 0, 255))
    if res.robot is not None:
        u, v = (cal.world_to_pixel(np.array([[res.robot.x, res.robot.y]]))[0] + 0.5) * s
        cv2.circle(big, (round(u), round(v)), 4, (255, 0, 0), -1)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), big)


def main(argv: list[str]) -> None:
    """Run the benchmark (see the module docstring)."""
    ap = argparse.ArgumentParser(prog="bench_vision", description=__doc__)
    ap.add_argument("--frames", type=int, default=500, help="frames per accuracy run")
    ap.add_argument("--seconds", type=float, default=2.0, help="seconds per speed run")
    ap.add_argument("--scenes", type=int, default=150, help="hard scenes per outline run")
    ap.add_argument("--outlines-only", action="store_true", help="only the outline measures")
    ap.add_argument("--seed", type=int, default=13_001, help="first seed of the outline runs")
    ap.add_argument("--figure", type=Path, help="write the outlines figure (PNG) here and stop")
    args = ap.parse_args(argv)
    if args.figure is not None:
        figure(args.figure)
        print(f"wrote {args.figure}")
        return
    outline = {
        f"{fw:.2f} m field ({100 * fw / 312:.2f} cm/px)": _outlines(fw, args.scenes, seed)
        for fw, seed in ((3.6576, args.seed), (7.5, args.seed + 1))
    }
    _print_outlines(outline)
    if args.outlines_only:
        return
    world = load_world("paper_known")
    paper = MarkerSpec()

    cal = default_calibration(world.field_size)
    render = Renderer(world, cal, RenderOptions(noise=2.0, blur=0.7))
    rng = np.random.default_rng(1)
    frames = [render.render(p, rng) for p in _free_poses(world, 50, seed=3)]
    # A stream: the robot drives 1 cm and turns 1 degree per frame.
    stream = [render.render((0.4 + 0.01 * k, 1.0, 0.0175 * k), rng) for k in range(50)]
    no_reuse = ObstacleDetector(cal)
    speeds = {
        "single frames, robot + obstacles (from scratch)": _speed(
            Localiser(cal), frames, args.seconds, 1
        ),
        "single frames, robot only": _speed(Localiser(cal), frames, args.seconds, 0),
        "stream, robot + obstacles every frame (node default; outlines reused)": _speed(
            Localiser(cal, track=True), stream, args.seconds, 1
        ),
        "stream, robot + obstacles every frame, reuse off (from scratch)": _speed(
            Localiser(cal, track=True, obstacles=no_reuse), stream, args.seconds, 1
        ),
        "stream, robot only": _speed(Localiser(cal, track=True), stream, args.seconds, 0),
    }

    acc = {
        name: _accuracy(world, opts, tilt, paper, args.frames, 5)
        for name, (opts, tilt) in CONDITIONS.items()
    }
    # As the node runs: tracking, obstacles on every frame (reused while the mask is unchanged).
    acc_stream = {
        name: _accuracy(world, opts, tilt, paper, args.frames, 1, track=True)
        for name, (opts, tilt) in CONDITIONS.items()
    }
    hard_opts, hard_tilt = CONDITIONS["hard (noise 6, blur 1.0, light +-30 %, tilt 0.25)"]
    sweep = {
        f"{d * 100:.0f} cm discs, {s * 100:.0f} cm apart": _accuracy(
            world, hard_opts, hard_tilt, MarkerSpec(diameter=d, spacing=s), args.frames // 2, 10**9
        )
        for d, s in ((0.03, 0.05), (0.04, 0.06), (0.06, 0.08))
    }

    # A fixed pure-Python workload, to compare this machine with others (a 2020s desktop
    # core takes about 0.1-0.15 s).
    c0 = time.process_time()
    sum(range(10_000_000))
    ref = time.process_time() - c0
    print(
        f"Localiser core on 320 x 240 frames ({os.cpu_count()} CPUs, shared; reference "
        f"workload sum(range(1e7)) took {ref:.2f} s CPU):\n"
    )
    print("| measure | frames/s (wall clock) | frames/s (CPU time) | CPU ms/frame | target |")
    print("|---|---|---|---|---|")
    for name, sp in speeds.items():
        print(
            f"| {name} | {sp['fps_wall']:.0f} | {sp['fps_cpu']:.0f} | "
            f"{sp['cpu_ms_per_frame']:.3f} | >= 1000 |"
        )
    node = speeds["stream, robot + obstacles every frame (node default; outlines reused)"]
    print(
        f"\nobstacle outlines in the node-default stream: measured {node['obstacles_measured']}, "
        f"reused {node['obstacles_reused']} times"
    )
    print("\nAccuracy on rendered frames at random obstacle-free poses (paper markers):\n")
    print("| measure | value | target |")
    print("|---|---|---|")
    for name, r in acc.items():
        print(
            f"| {name}: position p95 / max | {r['position_p95_cm']:.2f} / "
            f"{r['position_max_cm']:.2f} cm | <= 1 cm |"
        )
        print(
            f"| {name}: heading p95 / max | {r['heading_p95_deg']:.2f} / "
            f"{r['heading_max_deg']:.2f} deg | <= 3 deg |"
        )
        print(
            f"| {name}: obstacle IoU mean / min ({r['iou_frames']} frames) | "
            f"{r['iou_mean']:.3f} / {r['iou_min']:.3f} | info (outlines grown) |"
        )
        print(
            f"| {name}: robot not found / wrong, of {r['frames']} | {r['not_found']} / "
            f"{r['wrong_over_3cm_or_10deg']} | 0 / 0 |"
        )
        nx, ny, nt = r["mean_error2_over_variance_x_y_theta"]
        print(
            f"| {name}: covariance check, mean error^2 / reported variance (x, y, theta) | "
            f"{nx:.2f}, {ny:.2f}, {nt:.2f} | about 1 |"
        )
    print("\nStream mode (tracking; obstacles on every frame, outlines reused):\n")
    print("| measure | value | target |")
    print("|---|---|---|")
    for name, r in acc_stream.items():
        print(
            f"| {name}: position / heading p95 | {r['position_p95_cm']:.2f} cm / "
            f"{r['heading_p95_deg']:.2f} deg | <= 1 cm / <= 3 deg |"
        )
        print(
            f"| {name}: obstacle IoU mean / min ({r['iou_frames']} frames; outlines measured "
            f"{r['obstacles_measured']}, reused {r['obstacles_reused']}) | "
            f"{r['iou_mean']:.3f} / {r['iou_min']:.3f} | info (outlines grown) |"
        )
        print(
            f"| {name}: robot not found / wrong, of {r['frames']} | {r['not_found']} / "
            f"{r['wrong_over_3cm_or_10deg']} | 0 / 0 |"
        )
    print("\nMarker size sweep (hard condition):\n")
    print("| markers | position p95 | heading p95 | not found |")
    print("|---|---|---|---|")
    for name, r in sweep.items():
        print(
            f"| {name} | {r['position_p95_cm']:.2f} cm | {r['heading_p95_deg']:.2f} deg | "
            f"{r['not_found']} / {r['frames']} |"
        )
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(
        json.dumps(
            {
                "machine": {
                    "cpus": os.cpu_count(),
                    "python": platform.python_version(),
                    "reference_sum_range_1e7_cpu_s": ref,
                },
                "speed": speeds,
                "accuracy": acc,
                "accuracy_stream": acc_stream,
                "marker_sweep": sweep,
                "outlines": outline,
            },
            indent=2,
        )
    )
    print(f"\nwrote {OUT}")


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])
