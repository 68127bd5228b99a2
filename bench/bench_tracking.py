"""Benchmark of the localiser's obstacle tracker (issue 15 item 2).

Fresh random moving scenes (a new seed each run unless ``--seed``; printed): the paper's
12 ft x 8 ft field, 3-4 standing convex obstacles and 3 moving ones (each a constant velocity
bouncing off the edges, a closed patrol polyline or timed waypoints, 2-10 cm/s; some dropped in
later), the robot parked in its start corner. Every frame is rendered by the project renderer
with the sim camera's webcam noise (320 x 240, noise 2, blur 0.7) at 30 Hz and localised
through :class:`~hierplan.vision.executive.LocaliserExecutive` with the frame stamps, as the
localiser node runs it. Per scene the truth comes from ``World.obstacles_at``.

Reported: the velocity error of the moving obstacles' tracks, p50 / p95 (all frames once the
track is confirmed, and away from the motion's corners / bounces / stops: the truth velocity
constant within +-0.5 s); id switches (a truth obstacle's nearest track changing id), counted
two ways: over every frame (while two obstacles are one region in the image the nearest track
of one may be the other's, which kept its id) and over the frames in which the obstacle is at
least ``APART`` from every other one (its id then against its id when last apart: the ids
that survive a merge and split); frames
in which a never-moving obstacle was called moving (target 0) and how many such obstacles;
time from a mover's first confirmed track to it being called moving; frames/s of the node path
(localise + track, wall and CPU) and the tracker's own share (ms per frame).

``python -m bench.bench_tracking [--scenes N] [--seconds S] [--seed K]``; prints a Markdown
table and writes ``out/bench/tracking.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import shapely

from hierplan.errors import HierplanError
from hierplan.vision import Localiser, Renderer, RenderOptions, default_calibration
from hierplan.vision.executive import LocaliserExecutive, LocaliserRules
from hierplan.world import World, parse_world

OUT = Path(__file__).resolve().parents[1] / "out" / "bench" / "tracking.json"
FIELD = (3.6576, 2.4384)
RATE = 30.0
START = (0.25, 0.25, 0.0)
#: Least gap (m) between two obstacles' true outlines for them to be apart in the image (the
#: 320 x 240 camera's pixel is 1.1 cm on this field, blurred by 0.7 px).
APART = 0.03


def _polygon(rng: np.random.Generator, cx: float, cy: float, size: float) -> list[list[float]]:
    n = int(rng.integers(3, 7))
    angles = np.sort(rng.uniform(0.0, 2.0 * math.pi, n))
    angles += np.linspace(0.0, 0.3, n)  # spread: never two vertices at one angle
    r = size / 2.0 * rng.uniform(0.7, 1.0, n)
    return [[cx + float(a) * math.cos(t), cy + float(a) * math.sin(t)]
            for a, t in zip(r, angles, strict=True)]  # fmt: skip


def _scene(rng: np.random.Generator, seconds: float) -> World:
    """One random moving scene (retried until the world validates and the obstacles start
    apart from each other and from the robot)."""
    w, h = FIELD
    while True:
        centres: list[tuple[float, float, float]] = []
        obstacles: list[Any] = []

        def place(
            size: float, centres: list[tuple[float, float, float]] = centres
        ) -> tuple[float, float] | None:
            for _ in range(200):
                x = float(rng.uniform(0.3, w - 0.3))
                y = float(rng.uniform(0.3, h - 0.3))
                if math.dist((x, y), START[:2]) < 0.6:
                    continue
                if all(math.dist((x, y), c[:2]) > (size + c[2]) / 2 + 0.1 for c in centres):
                    centres.append((x, y, size))
                    return x, y
            return None

        for _ in range(int(rng.integers(3, 5))):
            size = float(rng.uniform(0.12, 0.25))
            at = place(size)
            if at is not None:
                obstacles.append(_polygon(rng, at[0], at[1], size))
        for k in range(3):
            size = float(rng.uniform(0.1, 0.18))
            at = place(size)
            if at is None:
                continue
            x, y = at
            speed = float(rng.uniform(0.02, 0.1))
            kind = ("velocity", "patrol", "waypoints")[k % 3]
            entry: dict[str, Any] = {"outline": _polygon(rng, x, y, size)}
            if kind == "velocity":
                a = float(rng.uniform(0.0, 2.0 * math.pi))
                entry["motion"] = {"velocity": [speed * math.cos(a), speed * math.sin(a)]}
            elif kind == "patrol":
                side = float(rng.uniform(0.2, 0.5))
                path = [[x, y], [x + side, y], [x + side, y + side], [x, y + side]]
                entry["motion"] = {"patrol": {"path": path, "speed": speed}}
            else:
                t0 = float(rng.uniform(2.0, seconds / 3))
                t1 = t0 + float(rng.uniform(5.0, seconds / 2))
                a = float(rng.uniform(0.0, 2.0 * math.pi))
                d = speed * (t1 - t0)
                entry["motion"] = {"waypoints": [[t0, x, y],
                                                 [t1, x + d * math.cos(a), y + d * math.sin(a)]]}  # fmt: skip
            if rng.random() < 0.3:
                entry["appear_at"] = float(rng.uniform(1.0, seconds / 2))
            obstacles.append(entry)
        data = {"name": "tracking", "field": list(FIELD), "start": list(START),
                "goal": [w - 0.25, h - 0.25], "obstacles": obstacles}  # fmt: skip
        try:
            return parse_world(data)
        except HierplanError:
            continue  # a motion that leaves the field, a vertex too close: draw again


def _centre(world: World, oid: int, t: float) -> np.ndarray:
    return np.asarray(dict(world.obstacles_at(t))[oid].centroid)


def _velocity(world: World, oid: int, t: float) -> np.ndarray:
    h = 1e-3
    return (_centre(world, oid, t + h) - _centre(world, oid, t)) / h


def _steady(world: World, oid: int, t: float) -> bool:
    """Whether the truth velocity is the same within +-0.5 s of ``t``."""
    v = _velocity(world, oid, t)
    present = {i for i, _ in world.obstacles_at(max(t - 0.5, 0.0))}
    return oid in present and all(
        float(np.linalg.norm(_velocity(world, oid, t + d) - v)) < 1e-6
        for d in (-0.5, -0.25, 0.25, 0.5)
        if t + d >= 0.0
    )


def _apart(world: World, t: float) -> set[int]:
    """The obstacles present at ``t`` whose true outlines are at least ``APART`` from every
    other obstacle's."""
    shapes = {
        oid: shapely.union_all([shapely.Polygon(p.vertices) for p in poly.pieces])
        for oid, poly in world.obstacles_at(t)
    }
    return {
        a
        for a, sa in shapes.items()
        if all(a == b or sa.distance(sb) >= APART for b, sb in shapes.items())
    }


def run_scene(world: World, seconds: float, seed: int) -> dict[str, Any]:
    """Render, localise and track one scene; the per-scene measures."""
    cal = default_calibration(world.field_size, 320, 240, 0.0)
    render = Renderer(world, cal, RenderOptions(noise=2.0, blur=0.7))
    ex = LocaliserExecutive(Localiser(cal, track=True), LocaliserRules(frozen_timeout=0.0))
    tracker = ex.tracker
    upd = tracker.update
    spent = [0.0]

    def timed(*args: Any, **kw: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return upd(*args, **kw)
        finally:
            spent[0] += time.perf_counter() - t0

    tracker.update = timed  # type: ignore[method-assign]
    rng = np.random.default_rng(seed)
    moving_ids = world.motions and {
        i for i, m in zip(world.outline_ids, world.motions, strict=True) if m.motion is not None
    }
    vel_all: list[float] = []
    vel_steady: list[float] = []
    last_id: dict[int, int] = {}
    last_apart_id: dict[int, int] = {}
    switches = 0
    switches_apart = 0
    false_frames = 0
    false_obstacles: set[int] = set()
    static_frames = 0
    first_seen: dict[int, float] = {}
    first_moving: dict[int, float] = {}
    wall = cpu = 0.0
    frames = 0
    for k in range(int(seconds * RATE)):
        t = k / RATE
        img = render.render(START, rng, t)
        w0, c0 = time.perf_counter(), time.process_time()
        out = ex.on_frame(img, now=t + 0.01, stamp=t)
        wall += time.perf_counter() - w0
        cpu += time.process_time() - c0
        frames += 1
        if out.tracks is None:
            continue
        apart = _apart(world, t)
        for oid, _ in world.obstacles_at(t):
            c = _centre(world, oid, t)
            near = [tr for tr in out.tracks if math.dist(tr.position, c) < 0.05]
            if not near:
                continue
            tr = min(near, key=lambda q: math.dist(q.position, c))
            if oid in last_id and last_id[oid] != tr.id:
                switches += 1
            last_id[oid] = tr.id
            if oid in apart:
                if oid in last_apart_id and last_apart_id[oid] != tr.id:
                    switches_apart += 1
                last_apart_id[oid] = tr.id
            if oid in moving_ids:
                v = _velocity(world, oid, t)
                first_seen.setdefault(oid, t)
                if float(np.linalg.norm(v)) == 0.0:
                    continue  # a waypoint mover before or after its motion
                if tr.moving:
                    first_moving.setdefault(oid, t)
                err = math.dist(tr.velocity, v)
                vel_all.append(err)
                if _steady(world, oid, t):
                    vel_steady.append(err)
            else:
                static_frames += 1
                if tr.moving:
                    false_frames += 1
                    false_obstacles.add(oid)
    # Time to classify: from first seen moving (a waypoint mover: its motion's start).
    to_classify = []
    for oid in moving_ids:
        if oid not in first_seen:
            continue
        start = first_seen[oid]
        m = world.motions[world.outline_ids.index(oid)]
        if m.motion is not None and hasattr(m.motion, "points"):
            start = max(start, m.appear_at + float(m.motion.points[0][0]))
        if oid in first_moving:
            to_classify.append(first_moving[oid] - start)
        else:
            to_classify.append(math.inf)
    return {
        "seed": seed,
        "frames": frames,
        "vel_all": vel_all,
        "vel_steady": vel_steady,
        "switches": switches,
        "switches_apart": switches_apart,
        "false_frames": false_frames,
        "false_obstacles": len(false_obstacles),
        "static_obstacles": len(set(world.outline_ids) - set(moving_ids)),
        "static_frames": static_frames,
        "to_classify": to_classify,
        "wall": wall,
        "cpu": cpu,
        "tracker": spent[0],
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", type=int, default=20)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--seed", type=int, default=None, help="first scene seed (default: clock)")
    args = ap.parse_args(argv)
    seed = args.seed if args.seed is not None else int(time.time()) % 1_000_000
    print(f"scenes {args.scenes} x {args.seconds:g} s, seeds {seed}..{seed + args.scenes - 1}")
    runs = []
    for s in range(seed, seed + args.scenes):
        world = _scene(np.random.default_rng(s), args.seconds)
        r = run_scene(world, args.seconds, s)
        runs.append(r)
        p95 = np.percentile(r["vel_steady"], 95) * 1000 if r["vel_steady"] else math.nan
        print(f"  seed {s}: steady velocity error p95 {p95:.1f} mm/s, id switches "
              f"{r['switches']} (apart {r['switches_apart']}), false moving frames "
              f"{r['false_frames']}", flush=True)  # fmt: skip
    va = np.array([e for r in runs for e in r["vel_all"]]) * 1000
    vs = np.array([e for r in runs for e in r["vel_steady"]]) * 1000
    tc = np.array([x for r in runs for x in r["to_classify"]])
    frames = sum(r["frames"] for r in runs)
    summary = {
        "seed": seed,
        "scenes": args.scenes,
        "seconds": args.seconds,
        "velocity_error_mm_s": {
            "p50": float(np.percentile(va, 50)),
            "p95": float(np.percentile(va, 95)),
        },
        "velocity_error_steady_mm_s": {
            "p50": float(np.percentile(vs, 50)),
            "p95": float(np.percentile(vs, 95)),
        },
        "id_switches": sum(r["switches"] for r in runs),
        "id_switches_apart": sum(r["switches_apart"] for r in runs),
        "false_moving_frames": sum(r["false_frames"] for r in runs),
        "static_frames": sum(r["static_frames"] for r in runs),
        "false_moving_obstacles": sum(r["false_obstacles"] for r in runs),
        "static_obstacles": sum(r["static_obstacles"] for r in runs),
        "movers": len(tc),
        "movers_never_classified": int(np.sum(~np.isfinite(tc))),
        "time_to_classify_s": {
            "p50": float(np.percentile(tc[np.isfinite(tc)], 50)),
            "p95": float(np.percentile(tc[np.isfinite(tc)], 95)),
            "max": float(np.max(tc[np.isfinite(tc)])),
        },
        "node_path_fps_wall": frames / sum(r["wall"] for r in runs),
        "node_path_fps_cpu": frames / sum(r["cpu"] for r in runs),
        "tracker_ms_per_frame": 1000 * sum(r["tracker"] for r in runs) / frames,
    }
    v, s_ = summary["velocity_error_mm_s"], summary["velocity_error_steady_mm_s"]
    t2 = summary["time_to_classify_s"]
    print("\n| measure | value |\n|---|---|")
    print(
        f"| velocity error, movers, all frames (p50 / p95) | {v['p50']:.1f} / {v['p95']:.1f} mm/s |"
    )
    print(f"| velocity error, away from corners/bounces/stops (p50 / p95) | "
          f"{s_['p50']:.1f} / {s_['p95']:.1f} mm/s |")  # fmt: skip
    print(f"| id switches (nearest track, every frame) | {summary['id_switches']} |")
    print(f"| id switches (apart from other obstacles) | {summary['id_switches_apart']} |")
    print(f"| static obstacles called moving | {summary['false_moving_obstacles']} of "
          f"{summary['static_obstacles']} ({summary['false_moving_frames']} of "
          f"{summary['static_frames']} frames) |")  # fmt: skip
    print(f"| time to classify a mover (p50 / p95 / max) | {t2['p50']:.2f} / {t2['p95']:.2f} / "
          f"{t2['max']:.2f} s ({summary['movers_never_classified']} of {summary['movers']} "
          "never) |")  # fmt: skip
    print(f"| node path (localise + track) | {summary['node_path_fps_wall']:.0f} frames/s wall, "
          f"{summary['node_path_fps_cpu']:.0f} CPU |")  # fmt: skip
    print(f"| tracker alone | {summary['tracker_ms_per_frame']:.3f} ms a frame |")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({"summary": summary, "runs": [
        {k: v for k, v in r.items() if not k.startswith("vel_")} for r in runs]}, indent=1))  # fmt: skip
    print(f"\nwrote {OUT}")
    return summary


if __name__ == "__main__":
    main()
