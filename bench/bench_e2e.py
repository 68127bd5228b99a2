"""End-to-end latency of the closed loop and the real-time factor it sustains.

``python -m bench.bench_e2e [--latency-runs N] [--time-scales K ...] [--repeats R]``; prints
Markdown tables and writes ``out/bench/e2e.json``. The six nodes run as separate processes (the
graph of ``hierplan demo``, Ice on 127.0.0.1).

**Latency** (paper_known, time scale 1, so every node clock is the system clock this process
reads too): a probe node in this process publishes the goal and listens to ``robot_pose``,
``trajectory`` and ``wheel_speeds`` while the robot drives from the start to the goal.

- the simulated camera stamps each image with the time it starts rendering it, and the
  localiser stamps ``robot_pose`` with its image's stamp;
- the rhc_planner solves from a pose as soon as it arrives (``solve_on_pose``; the newest pose
  when a solve is still running), publishes a wheel command from the new trajectory at once, and
  stamps every ``wheel_speeds`` message with the stamp of the pose its trajectory was solved
  from.

So for each image stamp S that appears on ``wheel_speeds``, latency = (time the probe received
the first command stamped S) - S: render, image transport, localisation, pose transport, the
wait for a free solver, the solve, and the command's transport. Split into stages: image stamp
-> ``robot_pose`` received by the probe, and the trajectory's own ``solve_time``. The share of
poses that got their own trajectory is reported too (the rest arrived while a solve ran and
were superseded by a newer one). Each process's CPU time over the run is read from /proc.

**Real-time factor**: for each time scale K, ``hierplan demo --time-scale K`` runs the known
scenario ``--repeats`` times; K is sustained when every run at K and at every smaller K reached
the goal with the robot disc never touching an obstacle (minimum clearance > 0 along the
ground truth) and no wheel command out of bounds. The machine is shared (2 cores, other
engineers' jobs): wall-clock numbers are under contention.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "out" / "bench" / "e2e.json"

sys.path.insert(0, str(ROOT))

_TICK = os.sysconf("SC_CLK_TCK")


def _secs(stamp: Any) -> float:
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def _key(stamp: Any) -> tuple[int, int]:
    return int(stamp.sec), int(stamp.nanosec)


def _cpu_s(pid: int) -> float | None:
    """User + system CPU time (s) of process ``pid`` so far, or None when it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / _TICK


def latency_run(log_dir: Path, timeout: float, rhc: dict[str, Any]) -> dict[str, Any]:
    """One known-map run at time scale 1 from start to goal; raw timings and CPU per node."""
    from geometry_msgs.msg import PoseStamped

    from hierplan.ros.bag import ros_session
    from hierplan.ros.qos import COMMAND, LATCHED, POSE, STATUS, TRAJECTORY
    from hierplan.runtime.graph import GraphConfig, scenario_graph
    from hierplan.runtime.procman import ProcessManager
    from hierplan.world import load_world
    from hierplan_msgs.msg import BSplineTrajectory, PlannerStatus, WheelSpeeds

    world = load_world("paper_known")
    specs = scenario_graph(GraphConfig(time_scale=1.0, params={"rhc_planner": rhc}))
    lock = threading.Lock()
    poses: dict[tuple[int, int], float] = {}  # image stamp -> probe receipt (wall)
    cmds: dict[tuple[int, int], float] = {}  # stamp -> first receipt of a command stamped so
    solves: dict[tuple[int, int], float] = {}  # trajectory start_time -> solve_time
    moving = [False]
    done = [False]
    with ProcessManager(log_dir=log_dir, sink=None) as pm, ros_session("bench_e2e") as ses:
        node = ses.node

        def on_pose(m: Any) -> None:
            with lock:
                poses.setdefault(_key(m.header.stamp), time.time())

        def on_traj(m: Any) -> None:
            with lock:
                solves.setdefault(_key(m.start_time), float(m.solve_time))

        def on_cmd(m: Any) -> None:
            now = time.time()
            with lock:
                if m.left > 0.0 or m.right > 0.0:
                    moving[0] = True
                cmds.setdefault(_key(m.header.stamp), now)

        def on_status(m: Any) -> None:
            if m.node.endswith("rhc_planner") and m.code == PlannerStatus.GOAL_REACHED:
                done[0] = True

        node.create_subscription(PoseStamped, "robot_pose", on_pose, POSE)
        node.create_subscription(BSplineTrajectory, "trajectory", on_traj, TRAJECTORY)
        node.create_subscription(WheelSpeeds, "wheel_speeds", on_cmd, COMMAND)
        node.create_subscription(PlannerStatus, "planner_status", on_status, STATUS)
        goal = PoseStamped()
        goal.header.frame_id = "map"
        goal.pose.position.x, goal.pose.position.y = world.goal
        goal.pose.orientation.w = 1.0
        pub = node.create_publisher(PoseStamped, "goal_pose", LATCHED)
        pub.publish(goal)
        pm.start_all(specs)
        pids = {name: child.proc.pid for name, child in pm.children.items()}

        def check() -> None:
            if [e for e in pm.poll() if not e.expected]:
                raise RuntimeError(f"a node died; logs in {log_dir}")

        # Measure from the first moving command on (start-up and IPOPT's warm-up excluded).
        deadline = time.monotonic() + 120.0
        while not moving[0]:
            ses.executor.spin_once(timeout_sec=0.05)
            check()
            if time.monotonic() > deadline:
                raise RuntimeError(f"the robot did not start within 120 s; logs in {log_dir}")
        with lock:
            t_start = time.time()
            poses.clear()
            cmds.clear()
            solves.clear()
        cpu0 = {n: _cpu_s(p) for n, p in pids.items()}
        t0 = time.monotonic()
        while not done[0] and time.monotonic() - t0 < timeout:
            ses.executor.spin_once(timeout_sec=0.05)
            check()
        wall = time.monotonic() - t0
        cpu1 = {n: _cpu_s(p) for n, p in pids.items()}
    cpu = {
        n: (c1 - c0) / wall
        for n in pids
        if (c0 := cpu0[n]) is not None and (c1 := cpu1[n]) is not None
    }
    with lock:
        return {
            "poses": {k: v for k, v in poses.items() if k[0] + 1e-9 * k[1] >= t_start - 1.0},
            "cmds": dict(cmds),
            "solves": dict(solves),
            "wall": wall,
            "goal_reached": done[0],
            "cpu_share": cpu,
        }


def latencies(raw: dict[str, Any]) -> dict[str, list[float]]:
    """Per pose that got its own wheel command: total, localise, pose -> command, solve (s)."""
    out: dict[str, list[float]] = {"total": [], "localise": [], "to_cmd": [], "solve": []}
    # A trajectory's start_time went through float seconds in the node: match to 5 us.
    starts = sorted((k[0] + 1e-9 * k[1], v) for k, v in raw["solves"].items())
    times = np.array([t for t, _ in starts])
    for key, got in raw["poses"].items():
        sent = raw["cmds"].get(key)
        if sent is None:
            continue
        stamp = key[0] + 1e-9 * key[1]
        out["total"].append(sent - stamp)
        out["localise"].append(got - stamp)
        out["to_cmd"].append(sent - got)
        if len(times):
            i = int(np.argmin(np.abs(times - stamp)))
            if abs(times[i] - stamp) < 5e-6:
                out["solve"].append(starts[i][1])
    return out


def demo_run(k: float, out: Path, timeout: float, rhc: dict[str, Any]) -> dict[str, Any]:
    """``hierplan demo --time-scale k`` on paper_known; its summary plus the wall time."""
    argv = [sys.executable, "-m", "hierplan.cli", "demo", "--out", str(out)]
    argv += ["--time-scale", f"{k:g}", "--timeout", f"{timeout:g}", "--stall", "20"]
    for name, value in rhc.items():
        argv += ["-p", f"rhc_planner.{name}={json.dumps(value)}"]
    t0 = time.monotonic()
    proc = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True)
    wall = time.monotonic() - t0
    summary_path = out / "summary.json"
    if not summary_path.exists():
        return {"time_scale": k, "ok": False, "error": proc.stdout[-2000:] + proc.stderr[-2000:]}
    s = json.loads(summary_path.read_text())
    clean = (
        bool(s.get("goal_reached"))
        and s.get("min_clearance_m") is not None
        and s["min_clearance_m"] > 0.0
        and s.get("wheel_commands_out_of_bounds") == 0
    )
    return {
        "time_scale": k,
        "ok": clean,
        "outcome": s.get("outcome"),
        "time_to_goal_s": s.get("time_to_goal_s"),
        "min_clearance_m": s.get("min_clearance_m"),
        "out_of_bounds": s.get("wheel_commands_out_of_bounds"),
        "trajectories": s.get("trajectories"),
        "solve_p50_s": s.get("solve_time_p50_s"),
        "solve_p99_s": s.get("solve_time_p99_s"),
        "wall_s": wall,
    }


def pct(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


def ms(v: float | None) -> str:
    return "-" if v is None else f"{v * 1e3:.1f}"


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--latency-runs", type=int, default=2, help="start-to-goal runs, K = 1")
    parser.add_argument("--timeout", type=float, default=120.0, help="wall s per run")
    parser.add_argument("--time-scales", type=float, nargs="*", default=[1.0, 2.0, 3.0, 4.0, 6.0])
    parser.add_argument("--repeats", type=int, default=2, help="demo runs per time scale")
    parser.add_argument(
        "--rhc",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="an rhc_planner parameter (YAML/JSON value), e.g. solve_on_pose=false",
    )
    args = parser.parse_args(argv)
    import yaml

    rhc: dict[str, Any] = {}
    for item in args.rhc:
        name, _, value = item.partition("=")
        rhc[name] = yaml.safe_load(value)
    out_root = ROOT / "out" / "bench"
    load0 = os.getloadavg()
    result: dict[str, Any] = {"cpus": os.cpu_count(), "load_avg_start": load0, "rhc": rhc}

    lat: dict[str, list[float]] = {"total": [], "localise": [], "to_cmd": [], "solve": []}
    n_poses = n_cmds = 0
    cpu_runs: list[dict[str, float]] = []
    reached = []
    for i in range(args.latency_runs):
        raw = latency_run(out_root / "e2e-logs" / f"latency{i}", args.timeout, rhc)
        for name, v in latencies(raw).items():
            lat[name] += v
        n_poses += len(raw["poses"])
        n_cmds += sum(1 for k in raw["poses"] if k in raw["cmds"])
        cpu_runs.append(raw["cpu_share"])
        reached.append(raw["goal_reached"])
    cpu = {n: float(np.median([c[n] for c in cpu_runs if n in c])) for n in cpu_runs[0]}
    result["latency"] = {
        name: {"p50": pct(v, 50), "p99": pct(v, 99), "n": len(v)} for name, v in lat.items()
    }
    result["latency"]["poses"] = n_poses
    result["latency"]["poses_with_own_command"] = n_cmds
    result["latency"]["goal_reached"] = reached
    result["cpu_share"] = cpu

    runs = []
    for k in args.time_scales:
        for i in range(args.repeats):
            run = demo_run(k, out_root / "e2e-runs" / f"k{k:g}-{i}", args.timeout, rhc)
            runs.append(run)
            print(f"  K={k:g} run {i}: {run.get('outcome')} ok={run['ok']}", flush=True)
    result["runs"] = runs
    sustained = None
    for k in sorted(args.time_scales):
        if all(r["ok"] for r in runs if r["time_scale"] == k):
            sustained = k
        else:
            break
    result["sustained_time_scale"] = sustained
    result["load_avg_end"] = os.getloadavg()

    print(
        f"Closed loop, paper_known, {os.cpu_count()} CPUs shared with other jobs "
        f"(load average {load0[0]:.1f} at the start, {result['load_avg_end'][0]:.1f} at the end)."
    )
    print(
        f"\nLatency, image stamp -> the wheel command computed from it (K = 1, "
        f"{args.latency_runs} start-to-goal runs, {n_cmds} of {n_poses} poses got their own "
        "command):\n"
    )
    print("| stage | p50 (ms) | p99 (ms) | n |")
    print("|---|---|---|---|")
    names = {
        "localise": "image stamp -> robot_pose received (render, transport, localise)",
        "to_cmd": "robot_pose received -> its wheel command received (wait, solve, transport)",
        "solve": "of which the solve (trajectory.solve_time)",
        "total": "**image stamp -> wheel command** (target p50 <= 20, p99 <= 50)",
    }
    for key, label in names.items():
        v = lat[key]
        print(f"| {label} | {ms(pct(v, 50))} | {ms(pct(v, 99))} | {len(v)} |")
    print("\nCPU share per process (CPU s / wall s, median over the latency runs):\n")
    print("| " + " | ".join(cpu) + " |")
    print("|" + "---|" * len(cpu))
    print("| " + " | ".join(f"{v:.2f}" for v in cpu.values()) + " |")
    print("\nReal-time factor (`hierplan demo --time-scale K`, paper_known):\n")
    print(
        "| K | run | outcome | time to goal (sim s) | min clearance (m) | out of bounds | wall s |"
    )
    print("|---|---|---|---|---|---|---|")
    for i, r in enumerate(runs):
        ttg = r.get("time_to_goal_s")
        clr = r.get("min_clearance_m")
        print(
            f"| {r['time_scale']:g} | {i % args.repeats} | {r.get('outcome', r.get('error'))} | "
            f"{'-' if ttg is None else f'{ttg:.1f}'} | {'-' if clr is None else f'{clr:.3f}'} | "
            f"{r.get('out_of_bounds', '-')} | {r.get('wall_s', 0.0):.1f} |"
        )
    print(f"\nsustained time scale: {sustained if sustained is not None else 'none'}")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=2) + "\n")
    print(f"\nwrote {OUT}")


if __name__ == "__main__":
    main(sys.argv[1:])
