"""Benchmark: the closed loop among non-convex obstacles (issue 13 item 3).

The bundled ``concave_field`` (a U-shaped trap across the straight line to the goal, an L)
and N random worlds of :func:`hierplan.sim.worlds.random_concave_world` (half the obstacles
an L or a U; 6 and 12 obstacles, alternating) run through the lockstep simulator in three
modes: known map with ground truth plus noise, known map with the camera rendered and
localised, unknown map with ground truth plus noise. Reported per mode: worlds at the goal,
collisions, the smallest clearance of the robot's disc from any obstacle's outline or the
field edge (ground truth), and every failure with its reason and the command that repeats it.

``python -m bench.bench_concave [--worlds N] [--seed S] [--jobs J] [--modes M,...]``; the worlds are written to
``out/bench/concave/worlds`` (``./hierplan sweep out/bench/concave/worlds [--camera]
[--unknown]`` runs them again), the rows and summaries to ``out/bench/concave.json``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from hierplan.runtime.env import workspace_root
from hierplan.sim.sweep import (
    SweepOptions,
    dir_jobs,
    format_progress,
    format_summary,
    lockstep_simulator,
    run_sweep,
    summarise,
)
from hierplan.sim.worlds import dump_world, random_concave_world
from hierplan.world import bundled_world_path, load_world

OUT = workspace_root() / "out" / "bench" / "concave.json"
WORLDS = workspace_root() / "out" / "bench" / "concave" / "worlds"
MODES = {
    "known_ground_truth": SweepOptions(),
    "known_camera": SweepOptions(camera=True),
    "unknown_ground_truth": SweepOptions(unknown=True),
}


def write_worlds(n: int, seed: int, directory: Path) -> list[str]:
    """``concave_field`` and ``n`` random concave worlds (seeds ``seed``..) as world files."""
    for old in directory.glob("*.yaml"):
        old.unlink()
    names = [dump_world(load_world(bundled_world_path("concave_field")),
                        directory / "concave_field.yaml").stem]  # fmt: skip
    for i in range(n):
        w = random_concave_world((6, 12)[i % 2], seed + i)
        names.append(dump_world(w, directory / f"{w.name}.yaml").stem)
    return names


def main(argv: list[str] | None = None) -> int:
    """Run the sweeps, print their summaries, write the JSON; exit 0."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", type=int, default=30, help="random concave worlds (default 30)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the first world (default 0)")
    ap.add_argument("--jobs", type=int, default=2, help="processes (default 2)")
    ap.add_argument("--modes", default=",".join(MODES), help=f"subset of {','.join(MODES)}")
    args = ap.parse_args(argv)
    modes = [m for m in args.modes.split(",") if m]
    unknown = sorted(set(modes) - set(MODES))
    if unknown:
        ap.error(f"--modes: unknown mode(s) {', '.join(unknown)} (have: {', '.join(MODES)})")
    names = write_worlds(args.worlds, args.seed, WORLDS)
    sim = lockstep_simulator()
    out: dict[str, Any] = {"worlds": names, "seed": args.seed, "modes": {}}
    if OUT.exists():
        old = json.loads(OUT.read_text())
        if old.get("worlds") == names and old.get("seed") == args.seed:
            out["modes"] = old.get("modes", {})  # the same worlds: keep the other modes' rows
    for mode in modes:
        base = MODES[mode]
        opts = SweepOptions(unknown=base.unknown, camera=base.camera, jobs=args.jobs)
        jobs, skipped = dir_jobs(WORLDS, seed=args.seed)
        print(f"## {mode}: {len(jobs)} worlds", flush=True)
        result = run_sweep(jobs, sim, opts, skipped,
                           progress=lambda d, t, r: print(format_progress(d, t, r), flush=True))  # fmt: skip
        print(format_summary(result), flush=True)
        out["modes"][mode] = {"summary": summarise(result.rows, result.skipped),
                              "rows": result.rows}  # fmt: skip
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(out, indent=1, default=str))
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
