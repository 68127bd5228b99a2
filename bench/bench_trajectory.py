"""Benchmark of the mid-level planner (issue 5).

1. Solve time of every receding-horizon step of the offline closed loop on the paper's known
   world and on random worlds (p50 / p99, wall clock and this process's CPU time: the machine is
   shared, so wall time includes waiting for a core). A step's solve time is every OCP solve
   it made (warm, fallback, retries) including the dense certificate of each; the whole-step
   CPU adds the set assignment, the guesses and the bookkeeping.
2. The paper's thesis: the feasible-set OCP against the monolithic OCP (every obstacle as
   nonlinear separating-line constraints) on worlds with 6, 25 and 50 obstacles -- the same
   start states, targets, horizon and cold-start guess for both; solve time and success rate
   (converged and certified on a dense grid). The feasible-set OCP is solved with the default
   solver (SQP, IPOPT as its fallback) and with IPOPT alone, the same solver as the monolithic
   OCP.

``python -m bench.bench_trajectory [--loops N] [--instances K] [--quick]``; prints Markdown
tables and writes ``out/bench/trajectory.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from hierplan.planning import plan_known
from hierplan.trajectory import (
    FeasibleSetOCP,
    InitialState,
    MonolithicOCP,
    OCPConfig,
    RecedingHorizonPlanner,
    RHCConfig,
    StepReport,
    assign_sets,
    min_clearance,
    rollout_guess,
    simulate,
)
from hierplan.world import World, load_world
from test.core.trajectory.worlds import random_world

REPO = Path(__file__).resolve().parent.parent
OUT = REPO / "out" / "bench" / "trajectory.json"


def _pct(v: list[float], q: float) -> float:
    return float(np.percentile(v, q)) if v else math.nan


class _TimedPlanner(RecedingHorizonPlanner):
    """The planner with the CPU time of every whole step recorded (the solves plus the set
    assignment, the guesses and the bookkeeping around them)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.step_cpu_ms: list[float] = []

    def step(self, t: float, pose: Any) -> StepReport:
        c0 = time.process_time()
        rep = super().step(t, pose)
        if rep.solve_ms > 0:
            self.step_cpu_ms.append((time.process_time() - c0) * 1e3)
        return rep


def rhc_loops(worlds: list[World]) -> list[dict[str, Any]]:
    """Closed loop on each world: per-step solve times, outcome, clearance."""
    rows = []
    for w in worlds:
        plan = plan_known(w)
        if plan.status != "ok":
            rows.append({"world": w.name, "status": plan.status})
            continue
        planner = _TimedPlanner(w.robot, RHCConfig())
        c0 = time.process_time()
        planner.ocp.warm_up()  # as the node does before its first solve
        warm_up_s = time.process_time() - c0
        t0 = time.perf_counter()
        res = simulate(w, plan.feasible_sets, plan.waypoints, planner=planner)
        wall = time.perf_counter() - t0
        xy = [(s.x, s.y) for s in res.samples]
        rows.append(
            {
                "world": w.name,
                "obstacles": len(w.obstacles),
                "sets": len(plan.feasible_sets),
                "status": "ok",
                "reached_goal": res.reached_goal,
                "steps": len(res.solve_ms),
                "failed_steps": res.failures,
                "sim_time_s": res.samples[-1].t,
                "run_wall_s": wall,
                "min_clearance_m": min_clearance(w, xy),
                "robot_radius_m": w.robot.radius,
                "wall_ms": res.solve_ms,
                "cpu_ms": res.cpu_ms,
                "step_cpu_ms": planner.step_cpu_ms,
                "warm_up_cpu_s": warm_up_s,
                "fallback_steps": sum("IPOPT" in r.solver_status for r in res.reports),
            }
        )
    return rows


def _instances(w: World, plan: Any, k: int) -> list[tuple[tuple[float, float, float], Any, int]]:
    """``k`` start states along the global path (heading along it), each with the next waypoint
    as target and the index of the set the state is in."""
    wp = plan.waypoints
    seg = np.hypot(*np.diff(wp, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    out = []
    for f in np.linspace(0.0, 0.7, k):
        s = f * cum[-1]
        i = min(int(np.searchsorted(cum, s, side="right")) - 1, len(seg) - 1)
        u = (wp[i + 1] - wp[i]) / max(seg[i], 1e-9)
        p = wp[i] + (s - cum[i]) * u
        th = math.atan2(u[1], u[0]) if f > 0 else w.start[2]
        if f == 0:
            p = np.array(w.start[:2])
        sets = [j for j, q in enumerate(plan.feasible_sets) if q.contains(p, 1e-6)]
        if not sets:
            continue
        out.append(((float(p[0]), float(p[1]), th), wp[i + 1], max(sets)))
    return out


def compare(counts: list[int], per_count: int, k: int) -> list[dict[str, Any]]:
    """Feasible-set vs monolithic OCP, cold solves from the same guesses."""
    rows = []
    for n in counts:
        worlds = (
            [load_world("paper_known")]
            if n == 6
            else [random_world(n, seed) for seed in range(1, per_count + 1)]
        )
        fs_ms, fs_cpu, mo_ms, mo_cpu, ip_cpu = [], [], [], [], []
        fs_ok = mo_ok = ip_ok = total = 0
        build_s = []
        size: tuple[int, int] = (0, 0)
        for w in worlds:
            plan = plan_known(w)
            if plan.status != "ok":
                continue
            fs = FeasibleSetOCP(w.robot)  # the default solver (SQP, IPOPT as its fallback)
            fs_ip = FeasibleSetOCP(w.robot, OCPConfig(solver="ipopt"))
            b0 = time.perf_counter()
            mono = MonolithicOCP(w)
            build_s.append(time.perf_counter() - b0)
            size = mono.size
            sup = [fs.basis.support(j) for j in range(fs.basis.pieces)]
            for pose, target, first in _instances(w, plan, k):
                guess = rollout_guess(fs.basis, w.robot, pose, [target])
                assign = assign_sets(guess, sup, plan.feasible_sets, first)
                r1 = fs.solve(
                    InitialState(*pose), target, [plan.feasible_sets[j] for j in assign], guess
                )
                r2 = mono.solve(pose, target, guess)
                r3 = fs_ip.solve(
                    InitialState(*pose), target, [plan.feasible_sets[j] for j in assign], guess
                )
                total += 1
                ip_ok += r3.ok
                ip_cpu.append(r3.cpu_ms)
                fs_ok += r1.ok
                mo_ok += r2.ok
                fs_ms.append(r1.solve_ms)
                fs_cpu.append(r1.cpu_ms)
                mo_ms.append(r2.solve_ms)
                mo_cpu.append(r2.cpu_ms)
        rows.append(
            {
                "obstacles": n,
                "worlds": len(worlds),
                "instances": total,
                "fs_success": fs_ok / total if total else math.nan,
                "fs_ipopt_success": ip_ok / total if total else math.nan,
                "fs_ipopt_cpu_ms_p50": _pct(ip_cpu, 50),
                "speedup_cpu_p50_same_solver": _pct(mo_cpu, 50) / _pct(ip_cpu, 50)
                if ip_cpu
                else math.nan,
                "mono_success": mo_ok / total if total else math.nan,
                "fs_wall_ms_p50": _pct(fs_ms, 50),
                "mono_wall_ms_p50": _pct(mo_ms, 50),
                "fs_cpu_ms_p50": _pct(fs_cpu, 50),
                "mono_cpu_ms_p50": _pct(mo_cpu, 50),
                "speedup_cpu_p50": _pct(mo_cpu, 50) / _pct(fs_cpu, 50) if fs_cpu else math.nan,
                "mono_build_s": float(np.mean(build_s)) if build_s else math.nan,
                "mono_nlp_size": list(size),
            }
        )
        print(f"  compared {n} obstacles", flush=True)
    return rows


def main(argv: list[str]) -> None:
    """Run the benchmark, print the tables, write the JSON."""
    ap = argparse.ArgumentParser(prog="bench_trajectory", description=__doc__)
    ap.add_argument("--loops", type=int, default=1, help="random worlds for the closed loop")
    ap.add_argument("--instances", type=int, default=3, help="OCP instances per world")
    ap.add_argument("--quick", action="store_true", help="paper world only, 6 and 25 obstacles")
    a = ap.parse_args(argv)
    worlds = [load_world("paper_known")]
    if not a.quick:
        worlds += [random_world(6, 100 + s) for s in range(a.loops)]
    print("closed loops ...", flush=True)
    loops = rhc_loops(worlds)
    print("\n### Receding-horizon solve time per step (offline closed loop)\n")
    print(
        "| world | obstacles | steps | failed steps | goal | min clearance (m) | "
        "wall p50 / p99 (ms) | CPU p50 / p99 (ms) | IPOPT fallbacks | whole step CPU p50 / p99 (ms) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in loops:
        if r["status"] != "ok":
            print(f"| {r['world']} | - | - | - | {r['status']} | - | - | - |")
            continue
        print(
            f"| {r['world']} | {r['obstacles']} | {r['steps']} | {r['failed_steps']} | "
            f"{'yes' if r['reached_goal'] else 'no'} | {r['min_clearance_m']:.3f} | "
            f"{_pct(r['wall_ms'], 50):.1f} / {_pct(r['wall_ms'], 99):.1f} | "
            f"{_pct(r['cpu_ms'], 50):.1f} / {_pct(r['cpu_ms'], 99):.1f} | "
            f"{r['fallback_steps']} | "
            f"{_pct(r['step_cpu_ms'], 50):.1f} / {_pct(r['step_cpu_ms'], 99):.1f} |"
        )
    ok = [r for r in loops if r["status"] == "ok"]
    all_wall = [v for r in ok for v in r["wall_ms"]]
    all_cpu = [v for r in ok for v in r["cpu_ms"]]
    all_step = [v for r in ok for v in r["step_cpu_ms"]]
    pooled = {
        "steps": len(all_cpu),
        "wall_ms_p50": _pct(all_wall, 50),
        "wall_ms_p99": _pct(all_wall, 99),
        "cpu_ms_p50": _pct(all_cpu, 50),
        "cpu_ms_p99": _pct(all_cpu, 99),
        "step_cpu_ms_p50": _pct(all_step, 50),
        "step_cpu_ms_p99": _pct(all_step, 99),
    }
    print(
        f"| all ({len(all_cpu)} steps) | | | | | | "
        f"{pooled['wall_ms_p50']:.1f} / {pooled['wall_ms_p99']:.1f} | "
        f"{pooled['cpu_ms_p50']:.1f} / {pooled['cpu_ms_p99']:.1f} | | "
        f"{pooled['step_cpu_ms_p50']:.1f} / {pooled['step_cpu_ms_p99']:.1f} |"
    )
    print("\nfeasible-set vs monolithic OCP ...", flush=True)
    counts = [6, 25] if a.quick else [6, 25, 50]
    comp = compare(counts, 1, a.instances)
    print("\n### Feasible-set OCP vs monolithic OCP (cold solves, same instances)\n")
    print(
        "| obstacles | instances | success FS / FS-IPOPT / mono | wall p50 FS / mono (ms) | "
        "CPU p50 FS / FS-IPOPT / mono (ms) | speed-up (CPU p50) FS / FS-IPOPT | "
        "mono NLP vars x cons |"
    )
    print("|---|---|---|---|---|---|---|")
    for r in comp:
        print(
            f"| {r['obstacles']} | {r['instances']} | {r['fs_success']:.0%} / "
            f"{r['fs_ipopt_success']:.0%} / {r['mono_success']:.0%} | "
            f"{r['fs_wall_ms_p50']:.1f} / {r['mono_wall_ms_p50']:.1f} | "
            f"{r['fs_cpu_ms_p50']:.1f} / {r['fs_ipopt_cpu_ms_p50']:.1f} / "
            f"{r['mono_cpu_ms_p50']:.1f} | {r['speedup_cpu_p50']:.1f}x / "
            f"{r['speedup_cpu_p50_same_solver']:.1f}x | "
            f"{r['mono_nlp_size'][0]} x {r['mono_nlp_size'][1]} |"
        )
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(
        json.dumps(
            {
                "machine": platform.platform(),
                "note": "2 shared cores; wall includes waiting for CPU, cpu_ms is this process",
                "loops": loops,
                "pooled": pooled,
                "comparison": comp,
            },
            indent=1,
        ),
        encoding="utf-8",
    )
    print(f"\nwrote {OUT.relative_to(REPO)}")


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])
