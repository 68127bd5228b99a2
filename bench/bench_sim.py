"""Benchmark: the lockstep whole-stack simulator's speed, and sweeps over fresh random worlds.

Speed: simulated seconds per CPU second of this process (one core; after the process's one
solver warm-up, as a sweep's workers run), on fresh random worlds of
6, 12 and 25 obstacles, with the camera rendered and localised (``camera=True``) and with
ground truth plus the noise model. Sweeps: ``./hierplan sweep`` semantics over N fresh random
worlds per mode (known and unknown map) with J processes: success, collisions, wheel bounds,
the failures with their reasons, and the wall time of the whole sweep.

``python -m bench.bench_sim [--speed N] [--sweep N] [--jobs J] [--seed S] [--camera-sweep N]``;
prints Markdown tables, writes out/bench/sim.json. Seeds default to the current time so every
measurement uses worlds nobody tuned to; the seed is printed and stored to reproduce it.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from typing import Any

from hierplan.runtime.env import workspace_root
from hierplan.sim.lockstep import SimConfig, simulate_world, warm_up
from hierplan.sim.sweep import (
    SweepOptions,
    format_progress,
    format_summary,
    lockstep_simulator,
    random_jobs,
)
from hierplan.sim.sweep import run_sweep as sweep
from hierplan.sim.worlds import random_world

OUT = workspace_root() / "out" / "bench" / "sim.json"


def speed(n: int, seed: int) -> dict[str, Any]:
    """Real-time factors (simulated s / CPU s, one process) per mode over ``n`` worlds."""
    out: dict[str, Any] = {}
    # The solver structures are built once per process (as in a sweep's parent): not counted.
    warm_up(random_world(6, seed), SimConfig(seed=seed))
    for camera in (False, True):
        factors, rows = [], []
        for i in range(n):
            w = random_world((6, 12, 25)[i % 3], seed + i)
            c0 = time.process_time()
            run = simulate_world(w, SimConfig(seed=seed + i, camera=camera))
            cpu = time.process_time() - c0
            factors.append(run.sim_time / cpu)
            rows.append({"world": w.name, "outcome": run.outcome, "sim_s": run.sim_time,
                         "cpu_s": cpu, "factor": run.sim_time / cpu})  # fmt: skip
        key = "camera" if camera else "ground_truth"
        out[key] = {"median_factor": statistics.median(factors), "min_factor": min(factors),
                    "runs": rows}  # fmt: skip
    return out


def run_sweeps(n: int, jobs: int, seed: int, camera_n: int) -> dict[str, Any]:
    """Sweeps of ``n`` fresh random worlds per map mode (and ``camera_n`` with the camera)."""
    sim = lockstep_simulator()
    out: dict[str, Any] = {}
    plans = [("known", False, False, n), ("unknown", True, False, n),
             ("known+camera", False, True, camera_n)]  # fmt: skip
    for label, unknown, camera, count in plans:
        if count <= 0:
            continue
        t0 = time.monotonic()
        res = sweep(random_jobs(count, (6, 12, 25), seed), sim,
                    SweepOptions(unknown=unknown, camera=camera, jobs=jobs),
                    progress=lambda d, t, row: print(format_progress(d, t, row), flush=True))  # fmt: skip
        wall = time.monotonic() - t0
        print(f"\n### {label}: {count} worlds from seed {seed}, {jobs} jobs, {wall / 60:.1f} min\n")
        print(format_summary(res))
        out[label] = {"seed": seed, "worlds": count, "jobs": jobs, "wall_s": wall,
                      **res.to_json()}  # fmt: skip
    return out


def main(argv: list[str]) -> None:
    ap = argparse.ArgumentParser(prog="bench_sim")
    ap.add_argument("--speed", type=int, default=6, help="worlds per speed mode (default 6)")
    ap.add_argument("--sweep", type=int, default=0, help="worlds per map-mode sweep (0: none)")
    ap.add_argument("--camera-sweep", type=int, default=0, help="worlds with the camera")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--seed", type=int, default=int(time.time()) % 1_000_000)
    a = ap.parse_args(argv)
    print(f"seed {a.seed}")
    report: dict[str, Any] = {"seed": a.seed}
    if a.speed > 0:
        sp = speed(a.speed, a.seed)
        report["speed"] = sp
        print("| mode | median x real time (1 core) | min |\n|---|---|---|")
        for key, v in sp.items():
            print(f"| {key} | {v['median_factor']:.1f} | {v['min_factor']:.1f} |")
    if a.sweep > 0 or a.camera_sweep > 0:
        report["sweeps"] = run_sweeps(a.sweep, a.jobs, a.seed + 100_000, a.camera_sweep)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(report, indent=1, default=str), encoding="utf-8")
    print(f"\nwrote {OUT}")


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])
