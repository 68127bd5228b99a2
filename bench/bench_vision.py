"""Benchmark of the overhead-camera localiser (issue 7, paper Sec. IV.B).

- Speed: frames per second of the localiser core on 320 x 240 rendered frames (target
  >= 1000/s for the full job: robot + obstacles on every frame), wall clock and this process's
  CPU time, median of seven runs; single frames (each searched whole, obstacles measured from
  scratch) and a stream (tracking, as the node runs: obstacle outlines reused while the dark
  mask is unchanged, and also with reuse off).
- Accuracy over rendered noisy frames at random obstacle-free poses: position error p95
  (target <= 1 cm), heading error p95 (<= 3 deg), obstacle intersection-over-union (>= 0.9),
  for the paper-sized markers under two conditions and for a sweep of marker sizes.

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
from shapely.geometry import Polygon

from hierplan.vision import (
    Localiser,
    MarkerSpec,
    ObstacleDetector,
    Renderer,
    RenderOptions,
    default_calibration,
)
from hierplan.world import World, load_world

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


def main(argv: list[str]) -> None:
    """Run the benchmark (see the module docstring)."""
    ap = argparse.ArgumentParser(prog="bench_vision", description=__doc__)
    ap.add_argument("--frames", type=int, default=500, help="frames per accuracy run")
    ap.add_argument("--seconds", type=float, default=2.0, help="seconds per speed run")
    args = ap.parse_args(argv)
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
            f"{r['iou_mean']:.3f} / {r['iou_min']:.3f} | >= 0.9 |"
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
            f"{r['iou_mean']:.3f} / {r['iou_min']:.3f} | >= 0.9 |"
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
            },
            indent=2,
        )
    )
    print(f"\nwrote {OUT}")


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])
