"""Benchmark: the safety filter in the lockstep simulator, on fresh random worlds.

Two questions (issue 15 item 5):

- **Is it minimally invasive?** ``./hierplan sweep`` semantics (the follower drives, the filter
  on as by default) over N fresh random worlds: how many commands it changed and in how many
  runs, above all in runs that reached the goal (target: never).
- **Does it prevent collisions?** Deliberately bad command streams replace the follower's
  (:attr:`hierplan.sim.lockstep.SimConfig.adversary`: ``ahead``, ``toward``, ``random``) on M
  fresh worlds each, with the filter (target: 0 collisions in ground truth, and the least
  clearance) and, as the control, without it (how many of the same streams hit something).

``python -m bench.bench_filter [--worlds N] [--adversarial M] [--jobs J] [--seed S] [--camera]``;
prints Markdown tables, writes out/bench/filter.json. The seed defaults to the clock, so the
worlds are fresh each run; it is printed and stored to reproduce the measurement.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from typing import Any

from hierplan.runtime.env import workspace_root
from hierplan.sim.lockstep import SimConfig, simulate_world
from hierplan.sim.sweep import (
    SweepOptions,
    format_progress,
    format_summary,
    lockstep_simulator,
    random_jobs,
    run_sweep,
)
from hierplan.sim.worlds import random_world

OUT = workspace_root() / "out" / "bench" / "filter.json"
ADVERSARIES = ("ahead", "toward", "random")
#: s of simulated time per adversarial run: long enough to reach an obstacle from the start
#: corner at full speed in the largest field and to push on it for a while.
ADVERSARY_T = 40.0


def follower_sweep(n: int, jobs: int, seed: int, camera: bool) -> dict[str, Any]:
    """``n`` fresh worlds (6, 12, 25 obstacles) driven by the follower, filter on."""
    t0 = time.monotonic()
    res = run_sweep(
        random_jobs(n, (6, 12, 25), seed),
        lockstep_simulator(),
        SweepOptions(camera=camera, jobs=jobs),
        progress=lambda d, t, row: print(
            format_progress(d, t, row) + f" filter {row['filter_interventions']}", flush=True
        ),
    )
    print(f"\n### follower: {n} worlds from seed {seed}, {time.monotonic() - t0:.0f} s\n")
    print(format_summary(res))
    fired = [
        {k: r[k] for k in ("world", "outcome", "filter_interventions", "command")}
        for r in res.rows
        if r["filter_interventions"]
    ]
    return {"seed": seed, "worlds": n, "camera": camera, "fired": fired, **res.to_json()}


def adversarial(m: int, seed: int) -> dict[str, Any]:
    """Every adversary on ``m`` fresh worlds, with and without the filter."""
    rows: list[dict[str, Any]] = []
    for i in range(m):
        world = random_world((6, 12, 25)[i % 3], seed + i)
        for adversary in ADVERSARIES:
            for on in (True, False):
                cfg = SimConfig(
                    seed=seed + i,
                    adversary=adversary,
                    safety_filter=on,
                    t_max=ADVERSARY_T,
                    stall_time=ADVERSARY_T,
                )
                run = simulate_world(world, cfg)
                row = {
                    "world": world.name,
                    "adversary": adversary,
                    "filter": on,
                    "outcome": run.outcome,
                    "collision": run.collision,
                    "min_clearance": run.min_clearance,
                    "interventions": run.filter_interventions,
                    "reason": run.reason if run.collision else "",
                }
                rows.append(row)
                print(
                    f"{world.name} {adversary:>6} filter {'on ' if on else 'off'} "
                    f"{run.outcome:>9} clearance {run.min_clearance:.4f} m"
                    + (f": {run.reason}" if run.collision else ""),
                    flush=True,
                )
    summary: dict[str, Any] = {}
    print("\n| adversary | filter | runs | collisions | least clearance m |\n|---|---|---|---|---|")
    for adversary in ADVERSARIES:
        for on in (True, False):
            sel = [r for r in rows if r["adversary"] == adversary and r["filter"] is on]
            s = {
                "runs": len(sel),
                "collisions": sum(r["collision"] for r in sel),
                "min_clearance": min(r["min_clearance"] for r in sel) if sel else None,
            }
            summary[f"{adversary}/{'on' if on else 'off'}"] = s
            least = "-" if s["min_clearance"] is None else f"{s['min_clearance']:.4f}"
            print(f"| {adversary} | {'on' if on else 'off'} | {s['runs']} | {s['collisions']} | "
                  f"{least} |")  # fmt: skip
    return {"seed": seed, "worlds": m, "summary": summary, "runs": rows}


def main(argv: list[str]) -> None:
    ap = argparse.ArgumentParser(prog="bench_filter")
    ap.add_argument("--worlds", type=int, default=30, help="follower runs (default 30)")
    ap.add_argument("--adversarial", type=int, default=9, help="worlds per adversary (9)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--seed", type=int, default=int(time.time()) % 1_000_000)
    ap.add_argument("--camera", action="store_true", help="follower runs with the camera")
    a = ap.parse_args(argv)
    print(f"seed {a.seed}")
    report: dict[str, Any] = {"seed": a.seed}
    if a.worlds > 0:
        report["follower"] = follower_sweep(a.worlds, a.jobs, a.seed, a.camera)
    if a.adversarial > 0:
        report["adversarial"] = adversarial(a.adversarial, a.seed + 500_000)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(report, indent=1, default=str), encoding="utf-8")
    print(f"\nwrote {OUT}")


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])
