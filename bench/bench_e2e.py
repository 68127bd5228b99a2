"""End-to-end latency of the closed loop and the real-time factor it sustains.

``python -m bench.bench_e2e [--seconds S] [--time-scales K ...]``; prints a Markdown table and
writes ``out/bench/e2e.json``. The six nodes run as separate processes (the same graph as
``hierplan demo``, Ice on 127.0.0.1); a probe node in this process publishes the goal and
listens to ``robot_pose``, ``trajectory`` and ``wheel_speeds``.

Latency, image stamp -> wheel command computed from it, at time scale 1 (node clocks = system
clock, shared by all processes on this machine):

- the localiser stamps ``robot_pose`` with its image's stamp (= the render time);
- each ``trajectory`` is solved from the newest pose the rhc_planner had when the solve began
  (header stamp - solve_time); we take the newest pose the probe had received by then;
- the wheel command computed from it is the first ``wheel_speeds`` stamped after that
  trajectory was published.

So latency = stamp(first command after trajectory k) - image stamp of the pose trajectory k
started from. It contains the camera-to-localiser transport, localisation, the wait for the
rhc_planner's next solve tick (period 0.1 s by default), the solve and the wait for the next
command tick (50 Hz). The split into stages is reported too.

Real-time factor: for each time scale K the graph runs for ``--seconds`` of wall time; the
achieved factor is the simulated time advanced (``/clock``) over the wall time, and the loop
"keeps up" when the rhc_planner still publishes trajectories at >= 80 % of its nominal rate per
simulated second and its pose is never stale. The machine is shared (2 cores, other engineers'
jobs), so these are wall-clock numbers under contention.
"""

from __future__ import annotations

import argparse
import bisect
import json
import os
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "out" / "bench" / "e2e.json"

sys.path.insert(0, str(ROOT))


def _secs(stamp: Any) -> float:
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def run_graph(time_scale: float, seconds: float, log_dir: Path) -> dict[str, Any]:
    """Run the known-map graph for ``seconds`` of wall time; return raw timings."""
    from geometry_msgs.msg import PoseStamped
    from rosgraph_msgs.msg import Clock

    from hierplan.ros.bag import ros_session
    from hierplan.ros.qos import COMMAND, LATCHED, POSE, STATUS, TRAJECTORY
    from hierplan.runtime.graph import GraphConfig, scenario_graph
    from hierplan.runtime.procman import ProcessManager
    from hierplan.world import load_world
    from hierplan_msgs.msg import BSplineTrajectory, PlannerStatus, WheelSpeeds

    world = load_world("paper_known")
    specs = scenario_graph(GraphConfig(time_scale=time_scale))
    lock = threading.Lock()
    poses: list[tuple[float, float]] = []  # (receipt wall time, image stamp)
    trajs: list[tuple[float, float]] = []  # (header stamp, solve_time)
    cmds: list[float] = []  # header stamps
    clock: list[tuple[float, float]] = []  # (wall, sim)
    stale = [0]
    with ProcessManager(log_dir=log_dir, sink=None) as pm, ros_session("bench_e2e") as ses:
        node = ses.node

        def on_pose(m: Any) -> None:
            with lock:
                poses.append((time.time(), _secs(m.header.stamp)))

        def on_traj(m: Any) -> None:
            with lock:
                trajs.append((_secs(m.header.stamp), float(m.solve_time)))

        def on_cmd(m: Any) -> None:
            with lock:
                cmds.append(_secs(m.header.stamp))

        def on_clock(m: Any) -> None:
            clock.append((time.monotonic(), _secs(m.clock)))

        def on_status(m: Any) -> None:
            if m.node.endswith("rhc_planner") and m.code == PlannerStatus.STALE_INPUT:
                stale[0] += 1

        node.create_subscription(PoseStamped, "robot_pose", on_pose, POSE)
        node.create_subscription(BSplineTrajectory, "trajectory", on_traj, TRAJECTORY)
        node.create_subscription(WheelSpeeds, "wheel_speeds", on_cmd, COMMAND)
        node.create_subscription(Clock, "/clock", on_clock, 10)
        node.create_subscription(PlannerStatus, "planner_status", on_status, STATUS)
        goal = PoseStamped()
        goal.header.frame_id = "map"
        goal.pose.position.x, goal.pose.position.y = world.goal
        goal.pose.orientation.w = 1.0
        pub = node.create_publisher(PoseStamped, "goal_pose", LATCHED)
        pub.publish(goal)
        pm.start_all(specs)
        # Measure from the first trajectory on (start-up, warm-up of IPOPT excluded).
        deadline = time.monotonic() + 120.0
        while not trajs and time.monotonic() < deadline:
            ses.executor.spin_once(timeout_sec=0.05)
            if [e for e in pm.poll() if not e.expected]:
                raise RuntimeError(f"a node died; logs in {log_dir}")
        if not trajs:
            raise RuntimeError(f"no trajectory within 120 s; logs in {log_dir}")
        with lock:
            poses.clear()
            trajs.clear()
            cmds.clear()
        clock.clear()
        stale[0] = 0
        t0 = time.monotonic()
        ses.spin_for(seconds)
        wall = time.monotonic() - t0
        died = [e.name for e in pm.poll() if not e.expected]
    with lock:
        return {
            "poses": list(poses),
            "trajs": list(trajs),
            "cmds": sorted(cmds),
            "clock": list(clock),
            "wall": wall,
            "stale": stale[0],
            "died": died,
        }


def latencies(raw: dict[str, Any]) -> dict[str, list[float]]:
    """Per trajectory: image->pose received, pose->solve end, solve end->command, total (s)."""
    poses = sorted(raw["poses"])
    recv = [p[0] for p in poses]
    cmds = raw["cmds"]
    out: dict[str, list[float]] = {"total": [], "localise": [], "to_solve": [], "to_cmd": []}
    for stamp, solve in raw["trajs"]:
        start = stamp - solve
        i = bisect.bisect_right(recv, start) - 1
        if i < 0:
            continue
        got, image = poses[i]
        j = bisect.bisect_right(cmds, stamp)
        if j >= len(cmds):
            continue
        out["total"].append(cmds[j] - image)
        out["localise"].append(got - image)
        out["to_solve"].append(stamp - got)
        out["to_cmd"].append(cmds[j] - stamp)
    return out


def pct(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


def ms(v: float | None) -> str:
    return "-" if v is None else f"{v * 1e3:.1f}"


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="wall seconds per run")
    parser.add_argument("--time-scales", type=float, nargs="+", default=[1.0, 2.0, 4.0])
    args = parser.parse_args(argv)
    log_root = ROOT / "out" / "bench" / "e2e-logs"
    result: dict[str, Any] = {"cpus": os.cpu_count(), "seconds": args.seconds, "runs": []}
    lat: dict[str, list[float]] | None = None
    for k in args.time_scales:
        raw = run_graph(k, args.seconds, log_root / f"k{k:g}")
        clock = raw["clock"]
        if len(clock) >= 2:
            achieved = (clock[-1][1] - clock[0][1]) / (clock[-1][0] - clock[0][0])
            sim_span = clock[-1][1] - clock[0][1]
        else:  # time scale 1: no /clock, node clocks are the wall clock
            achieved, sim_span = 1.0, raw["wall"]
        traj_rate = len(raw["trajs"]) / sim_span if sim_span > 0 else 0.0
        run = {
            "time_scale": k,
            "achieved_factor": achieved,
            "trajectories_per_sim_s": traj_rate,
            "commands_per_sim_s": len(raw["cmds"]) / sim_span if sim_span > 0 else 0.0,
            "stale_pose_reports": raw["stale"],
            "dead_nodes": raw["died"],
            "keeps_up": traj_rate >= 0.8 * 10.0 and raw["stale"] == 0 and not raw["died"],
            "solve_time_p50_s": pct([s for _, s in raw["trajs"]], 50),
        }
        if k == 1.0:
            lat = latencies(raw)
            run["latency"] = {
                name: {"p50": pct(v, 50), "p99": pct(v, 99), "n": len(v)} for name, v in lat.items()
            }
        result["runs"].append(run)
    sustained = max((r["achieved_factor"] for r in result["runs"] if r["keeps_up"]), default=None)
    result["sustained_real_time_factor"] = sustained

    print(f"Closed loop, paper_known, {os.cpu_count()} CPUs shared with other jobs, wall clock.\n")
    if lat is not None:
        print("Latency from an image's stamp to the wheel command computed from it (K = 1):\n")
        print("| stage | p50 (ms) | p99 (ms) | n |")
        print("|---|---|---|---|")
        names = {
            "localise": "image stamp -> robot_pose received",
            "to_solve": "pose received -> trajectory published (tick wait + solve)",
            "to_cmd": "trajectory -> next wheel command",
            "total": "**image stamp -> wheel command** (target p50 <= 20, p99 <= 50)",
        }
        for key, label in names.items():
            v = lat[key]
            print(f"| {label} | {ms(pct(v, 50))} | {ms(pct(v, 99))} | {len(v)} |")
    print("\nReal-time factor:\n")
    print(
        "| time scale K | achieved sim/wall | trajectories per sim s (nominal 10) | stale pose | keeps up |"
    )
    print("|---|---|---|---|---|")
    for r in result["runs"]:
        print(
            f"| {r['time_scale']:g} | {r['achieved_factor']:.2f} | "
            f"{r['trajectories_per_sim_s']:.1f} | {r['stale_pose_reports']} | "
            f"{'yes' if r['keeps_up'] else 'no'} |"
        )
    print(f"\nsustained real-time factor: {sustained if sustained is not None else 'none'}")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=2) + "\n")
    print(f"\nwrote {OUT}")


if __name__ == "__main__":
    main(sys.argv[1:])
