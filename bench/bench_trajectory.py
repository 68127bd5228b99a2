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
   solver (SQP, IPOPT as its fallback) and with IPOPT alone, the monolithic OCP with IPOPT and
   (6 obstacles only: at 25 one cold SQP solve took 13-23 s) with the SQP. Every solver is
   primed before it is timed (the first call of a CasADi solver allocates its memory).
3. The same thesis *as used*: the receding-horizon loop of :func:`simulate` on the same worlds,
   once with the feasible-set OCP as shipped (warm-started from its previous plan) and once
   with the monolithic OCP in the same loop (:class:`MonolithicPlanner`: the previous plan
   shifted as the guess, the previous separating lines moved with the time grid, and with or
   without IPOPT's multiplier warm start); per-step CPU p50 / p99, failed steps, and success =
   goal reached, no collision (clearance >= radius - 1 mm) and every command within the wheel
   limits. ``--mono-sqp-loop`` adds the monolithic loop with the SQP (6 obstacles).

4. ``--qp-compare`` (alone): the closed loops of 1. once per SQP variant (QP solver DAQP or
   qpOASES, SQP iteration limit), pooled: CPU per step p50 / p90 / p99 / max, SQP iterations,
   goals, failed steps and IPOPT fallbacks (``out/bench/trajectory_qp.json``).

``python -m bench.bench_trajectory [--loops N] [--instances K] [--quick] [--no-rhc-compare]
[--rhc-worlds K] [--mono-sqp-loop] [--qp-compare]``; prints Markdown tables and writes
``out/bench/trajectory.json``.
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
from hierplan.trajectory.monolithic import MonolithicPlanner
from hierplan.world import World, load_world
from test.core.trajectory.worlds import random_world

REPO = Path(__file__).resolve().parent.parent
OUT = REPO / "out" / "bench" / "trajectory.json"


def _pct(v: list[float], q: float) -> float:
    return float(np.percentile(v, q)) if v else math.nan


def _fmt(v: float, spec: str) -> str:
    return "-" if math.isnan(v) else format(v, spec)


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


def rhc_loops(worlds: list[World], ocp: OCPConfig | None = None) -> list[dict[str, Any]]:
    """Closed loop on each world: per-step solve times, outcome, clearance (``ocp``: the OCP
    configuration, default :class:`OCPConfig`)."""
    rows = []
    for w in worlds:
        plan = plan_known(w)
        if plan.status != "ok":
            rows.append({"world": w.name, "status": plan.status})
            continue
        planner = _TimedPlanner(w.robot, RHCConfig(ocp=ocp or OCPConfig()))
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
                "iterations": [r.iterations for r in res.reports if r.solve_ms > 0],
            }
        )
    return rows


#: The SQP variants of ``--qp-compare``: (QP solver, SQP iteration limit).
QP_VARIANTS = (("qpoases", 20), ("qpoases", 10), ("daqp", 20), ("daqp", 10), ("daqp", 6))


def qp_compare(worlds: list[World]) -> list[dict[str, Any]]:
    """The offline closed loop on ``worlds`` once per SQP variant of :data:`QP_VARIANTS`:
    pooled per-step CPU percentiles, SQP iterations, goals, failed steps, IPOPT fallbacks."""
    out = []
    for qp, limit in QP_VARIANTS:
        print(f"  {qp}, at most {limit} SQP iterations", flush=True)
        rows = [
            r
            for r in rhc_loops(worlds, OCPConfig(qp_solver=qp, sqp_max_iter=limit))
            if r["status"] == "ok"
        ]
        cpu = [v for r in rows for v in r["cpu_ms"]]
        its = [float(v) for r in rows for v in r["iterations"]]
        out.append(
            {
                "qp_solver": qp,
                "sqp_max_iter": limit,
                "worlds": len(rows),
                "goals": sum(bool(r["reached_goal"]) for r in rows),
                "steps": len(cpu),
                "failed_steps": sum(int(r["failed_steps"]) for r in rows),
                "fallback_steps": sum(int(r["fallback_steps"]) for r in rows),
                "cpu_ms": {q: _pct(cpu, q) for q in (50, 90, 99, 100)},
                "iterations": {q: _pct(its, q) for q in (50, 99)},
                "sim_time_s": [round(float(r["sim_time_s"]), 2) for r in rows],
            }
        )
    return out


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


def _comparison_worlds(n: int, per_count: int) -> list[World]:
    """The worlds of the comparison: the paper's for 6 obstacles, else random seeds 1..."""
    if n == 6:
        return [load_world("paper_known")]
    return [random_world(n, seed) for seed in range(1, per_count + 1)]


def compare(counts: list[int], per_count: int, k: int, sqp_max: int = 6) -> list[dict[str, Any]]:
    """Feasible-set vs monolithic OCP, cold solves from the same guesses (the monolithic OCP
    also with the SQP up to ``sqp_max`` obstacles)."""
    rows = []
    for n in counts:
        worlds = _comparison_worlds(n, per_count)
        fs_ms, fs_cpu, mo_ms, mo_cpu, ip_cpu, sq_cpu = [], [], [], [], [], []
        fs_ok = mo_ok = ip_ok = sq_ok = total = 0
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
            mono_sqp = MonolithicOCP(w, solver="sqpmethod") if n <= sqp_max else None
            sup = [fs.basis.support(j) for j in range(fs.basis.pieces)]
            inst = _instances(w, plan, k)
            # Every solver is primed before timing (the first call of a CasADi solver
            # allocates its memory: 10-30 ms): the feasible-set OCPs as the node does
            # (warm_up), the monolithic ones by one untimed solve of the first instance.
            fs.warm_up()
            fs_ip.warm_up()
            if inst:
                pose0, target0, _ = inst[0]
                for m in (mono, mono_sqp):
                    if m is not None:
                        m.solve(pose0, target0, rollout_guess(fs.basis, w.robot, pose0, [target0]))
            for pose, target, first in inst:
                guess = rollout_guess(fs.basis, w.robot, pose, [target])
                assign = assign_sets(guess, sup, plan.feasible_sets, first)
                r1 = fs.solve(
                    InitialState(*pose), target, [plan.feasible_sets[j] for j in assign], guess
                )
                r2 = mono.solve(pose, target, guess)
                r3 = fs_ip.solve(
                    InitialState(*pose), target, [plan.feasible_sets[j] for j in assign], guess
                )
                if mono_sqp is not None:
                    r4 = mono_sqp.solve(pose, target, guess)
                    sq_ok += r4.ok
                    sq_cpu.append(r4.cpu_ms)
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
                "mono_sqp_success": sq_ok / total if (total and sq_cpu) else math.nan,
                "mono_sqp_cpu_ms_p50": _pct(sq_cpu, 50),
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


def _loop_row(w: World, plan: Any, planner: Any, label: str) -> dict[str, Any]:
    """One closed loop with ``planner`` (warmed up first, as in the node)."""
    c0 = time.process_time()
    planner.ocp.warm_up()
    warm_up_s = time.process_time() - c0
    c0 = time.process_time()
    res = simulate(w, plan.feasible_sets, plan.waypoints, planner=planner)
    run_cpu = time.process_time() - c0
    xy = [(s.x, s.y) for s in res.samples]
    clear = min_clearance(w, xy)
    lo, hi = w.robot.min_wheel_speed, w.robot.max_wheel_speed
    u = [v for s in res.samples for v in (s.u_left, s.u_right)]
    in_limits = all(lo - 1e-9 <= v <= hi + 1e-9 for v in u)
    collision_free = clear >= w.robot.radius - 1e-3
    return {
        "world": w.name,
        "obstacles": len(w.obstacles),
        "ocp": label,
        "reached_goal": res.reached_goal,
        "collision_free": collision_free,
        "wheels_in_limits": in_limits,
        "success": res.reached_goal and collision_free and in_limits,
        "steps": len(res.cpu_ms),
        "failed_steps": res.failures,
        "sim_time_s": res.samples[-1].t,
        "min_clearance_m": clear,
        "wheel_range_ms": [min(u), max(u)],
        "cpu_ms": res.cpu_ms,
        "cpu_ms_p50": _pct(res.cpu_ms, 50),
        "cpu_ms_p99": _pct(res.cpu_ms, 99),
        "run_cpu_s": run_cpu,
        "warm_up_cpu_s": warm_up_s,
        "message": res.message,
    }


def rhc_compare(counts: list[int], per_count: int, mono_sqp_loop: bool) -> list[dict[str, Any]]:
    """The receding-horizon loop with each OCP on the comparison worlds."""
    rows = []
    for w in [w for n in counts for w in _comparison_worlds(n, per_count)]:
        n = len(w.obstacles)
        plan = plan_known(w)
        if plan.status != "ok":
            continue
        variants: list[tuple[str, Any]] = [
            ("feasible-set (SQP, IPOPT fallback)", RecedingHorizonPlanner(w.robot, RHCConfig())),
            ("monolithic IPOPT, shifted guess", MonolithicPlanner(w, RHCConfig())),
            (
                "monolithic IPOPT, shifted guess + multipliers",
                MonolithicPlanner(w, RHCConfig(), multipliers=True),
            ),
        ]
        if mono_sqp_loop and n <= 6:
            variants.append(
                (
                    "monolithic SQP, shifted guess",
                    MonolithicPlanner(w, RHCConfig(), solver="sqpmethod"),
                )
            )
        for label, planner in variants:
            rows.append(_loop_row(w, plan, planner, label))
            print(f"  loop {w.name}: {label}", flush=True)
    return rows


def main(argv: list[str]) -> None:
    """Run the benchmark, print the tables, write the JSON."""
    ap = argparse.ArgumentParser(prog="bench_trajectory", description=__doc__)
    ap.add_argument("--loops", type=int, default=1, help="random worlds for the closed loop")
    ap.add_argument("--instances", type=int, default=3, help="OCP instances per world")
    ap.add_argument("--quick", action="store_true", help="paper world only, 6 and 25 obstacles")
    ap.add_argument(
        "--no-rhc-compare", action="store_true", help="skip the closed-loop OCP comparison"
    )
    ap.add_argument(
        "--rhc-worlds", type=int, default=1, help="random worlds per count for the loop comparison"
    )
    ap.add_argument(
        "--mono-sqp-loop", action="store_true", help="also the monolithic loop with the SQP (6)"
    )
    ap.add_argument(
        "--qp-compare",
        action="store_true",
        help="only the closed loops once per SQP variant (QP solver, iteration limit)",
    )
    a = ap.parse_args(argv)
    load0 = os.getloadavg()
    print(f"load average at start: {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}", flush=True)
    worlds = [load_world("paper_known")]
    if not a.quick:
        worlds += [random_world(6, 100 + s) for s in range(a.loops)]
    if a.qp_compare:
        print("closed loops per SQP variant ...", flush=True)
        qp_rows = qp_compare(worlds)
        print("\n### SQP variants in the offline closed loop (pooled over the worlds)\n")
        print(
            "| QP solver | SQP iterations at most | goals | steps | failed steps | "
            "IPOPT fallbacks | CPU p50 / p90 / p99 / max (ms) | SQP iterations p50 / p99 |"
        )
        print("|---|---|---|---|---|---|---|---|")
        for q in qp_rows:
            c, it = q["cpu_ms"], q["iterations"]
            print(
                f"| {q['qp_solver']} | {q['sqp_max_iter']} | {q['goals']}/{q['worlds']} | "
                f"{q['steps']} | {q['failed_steps']} | {q['fallback_steps']} | "
                f"{c[50]:.1f} / {c[90]:.1f} / {c[99]:.1f} / {c[100]:.1f} | "
                f"{it[50]:.0f} / {it[99]:.0f} |"
            )
        out = OUT.with_name("trajectory_qp.json")
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps({"machine": platform.platform(), "variants": qp_rows}, indent=1))
        print(f"\nload average at the end: {os.getloadavg()[0]:.2f}\nwrote {out}")
        return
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
        "| obstacles | instances | success FS / FS-IPOPT / mono / mono-SQP | "
        "wall p50 FS / mono (ms) | CPU p50 FS / FS-IPOPT / mono / mono-SQP (ms) | "
        "speed-up (CPU p50) FS / FS-IPOPT | mono NLP vars x cons |"
    )
    print("|---|---|---|---|---|---|---|")
    for r in comp:
        print(
            f"| {r['obstacles']} | {r['instances']} | {r['fs_success']:.0%} / "
            f"{r['fs_ipopt_success']:.0%} / {r['mono_success']:.0%} / "
            f"{_fmt(r['mono_sqp_success'], '.0%')} | "
            f"{r['fs_wall_ms_p50']:.1f} / {r['mono_wall_ms_p50']:.1f} | "
            f"{r['fs_cpu_ms_p50']:.1f} / {r['fs_ipopt_cpu_ms_p50']:.1f} / "
            f"{r['mono_cpu_ms_p50']:.1f} / {_fmt(r['mono_sqp_cpu_ms_p50'], '.1f')} | "
            f"{r['speedup_cpu_p50']:.1f}x / "
            f"{r['speedup_cpu_p50_same_solver']:.1f}x | "
            f"{r['mono_nlp_size'][0]} x {r['mono_nlp_size'][1]} |"
        )
    rhc_comp: list[dict[str, Any]] = []
    if not a.no_rhc_compare:
        print("\nfeasible-set vs monolithic OCP in the receding-horizon loop ...", flush=True)
        rhc_comp = rhc_compare(counts, a.rhc_worlds, a.mono_sqp_loop)
        print("\n### Feasible-set OCP vs monolithic OCP in the receding-horizon loop\n")
        print(
            "| world | obstacles | OCP | steps | failed steps | success (goal, clearance, "
            "wheels) | min clearance (m) | CPU p50 / p99 per step (ms) | speed-up p50 / p99 |"
        )
        print("|---|---|---|---|---|---|---|---|---|")
        base: dict[str, dict[str, Any]] = {}
        for r in rhc_comp:
            if r["ocp"].startswith("feasible-set"):
                base[r["world"]] = r
            b = base.get(r["world"])
            sp = (
                f"{r['cpu_ms_p50'] / b['cpu_ms_p50']:.1f}x / {r['cpu_ms_p99'] / b['cpu_ms_p99']:.1f}x"
                if b is not None and b is not r
                else "-"
            )
            print(
                f"| {r['world']} | {r['obstacles']} | {r['ocp']} | {r['steps']} | "
                f"{r['failed_steps']} | {'yes' if r['success'] else 'no'} "
                f"({'y' if r['reached_goal'] else 'n'}, {'y' if r['collision_free'] else 'n'}, "
                f"{'y' if r['wheels_in_limits'] else 'n'}) | {r['min_clearance_m']:.3f} | "
                f"{r['cpu_ms_p50']:.1f} / {r['cpu_ms_p99']:.1f} | {sp} |"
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
                "rhc_comparison": rhc_comp,
                "load_average_start": list(load0),
                "load_average_end": list(os.getloadavg()),
            },
            indent=1,
        ),
        encoding="utf-8",
    )
    load1 = os.getloadavg()
    print(f"load average at the end: {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")
    print(f"\nwrote {OUT.relative_to(REPO)}")


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])
