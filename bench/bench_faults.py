"""Benchmark: the fault suite (issue 14) on the real node graph.

Each fault runs on a fresh graph (the six processes of ``hierplan up`` on a world with a goal,
:class:`hierplan.ros.faults.FaultRig`), injected ``--after`` seconds (default 3) after the robot
started moving. Faults: SIGKILL and SIGSTOP (SIGCONT ``--pause`` s later) of every node, an
emulator restart, 30 % camera frame loss, frames delayed 0.3 s, a frozen camera (the same image
again, or no frames, for ``--pause`` s), garbage and valid-looking-but-wrong messages from a
foreign publisher on every subscribed topic (20 Hz for ``--hostile`` s), two CPU hogs beside the
graph. The process faults run with respawn off and on (``--respawn off|on|both``); the others,
which kill no process, with respawn off (``--all-modes``: both). Reported per run (ground truth
from the emulator; :func:`hierplan.faults.measure_fault`): stop time (until the speed of the
fastest wheel point stays under 5 mm/s for 1 s), distance after the fault, recovery time (from
the fault's end to the first motion after the stop), goal reached, minimum clearance of the
disc from obstacles and the field's edge after the fault, commands that reached the emulator out
of bounds, collisions.

Then (``--fuzz N``, default 10000; 0: skip) a fuzz run: N messages across every subscribed
topic (:func:`hierplan.ros.fuzz.fuzz`, seeded) into the driving graph as fast as this process
publishes them, every node's RSS (``VmRSS``) before, at its peak and after.

``python -m bench.bench_faults [--only NAME ...] [--respawn off|on|both] [--fuzz N] [--seed S]``;
prints Markdown tables, writes out/bench/faults.json. Each run takes 20-90 s of wall time.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hierplan.faults import measure_fault
from hierplan.ros.faults import FaultRig, cpu_hogs, rss_bytes, topic
from hierplan.ros.fuzz import SUBSCRIBED, fuzz, hostile
from hierplan.runtime.env import workspace_root

ROOT = workspace_root()
OUT = ROOT / "out" / "bench" / "faults.json"
NODES = ("sim_camera", "localiser", "global_planner", "rhc_planner", "terk_bridge",
         "qwerk_emulator")  # fmt: skip


@dataclass(frozen=True)
class Fault:
    """One fault: ``kind`` (kill, stop, restart, camera, hostile, hogs), its target (a node,
    a topic) and settings."""

    name: str
    kind: str
    target: str = ""
    settings: dict[str, Any] = field(default_factory=dict)
    ends: bool = True  # whether the fault is lifted (SIGCONT, input stops, ...)


def faults() -> list[Fault]:
    """The whole suite, in the order it runs."""
    out = [Fault(f"SIGKILL {n}", "kill", n, ends=False) for n in NODES]
    out += [Fault(f"SIGSTOP {n}", "stop", n) for n in NODES]
    out.append(Fault("emulator restart", "restart", "qwerk_emulator"))
    out.append(Fault("camera 30 % frame loss", "camera", settings={"drop_rate": 0.3}, ends=False))
    out.append(Fault("camera frames 0.3 s late", "camera", settings={"delay": 0.3}, ends=False))
    out.append(Fault("camera frozen (same image)", "camera", settings={"freeze": "repeat"}))
    out.append(Fault("camera frozen (no frames)", "camera", settings={"freeze": "silent"}))
    for t in SUBSCRIBED:
        out.append(Fault(f"garbage on {t.name}", "hostile", t.name, {"kind": "garbage"}))
        out.append(Fault(f"wrong on {t.name}", "hostile", t.name, {"kind": "wrong"}))
    out.append(Fault("two CPU hogs", "hogs", settings={"n": 2}))
    return out


def inject(
    rig: FaultRig, f: Fault, a: argparse.Namespace, rng: np.random.Generator
) -> float | None:
    """Apply ``f``; returns the wall time it was lifted (``None``: it stays)."""
    if f.kind == "kill":
        rig.signal(f.target, signal.SIGKILL)
        return None
    if f.kind == "stop":
        rig.signal(f.target, signal.SIGSTOP)
        time.sleep(a.pause)
        rig.signal(f.target, signal.SIGCONT)
        return time.time()
    if f.kind == "restart":
        rig.restart(f.target)
        return time.time()
    if f.kind == "camera":
        rig.set_camera(**f.settings)
        if not f.ends:
            return None
        time.sleep(a.pause)
        rig.set_camera(freeze="")
        return time.time()
    if f.kind == "hostile":
        t = topic(f.target)
        end = time.time() + a.hostile
        while time.time() < end:
            rig.publish(t, hostile(t.name, rig.world, rig.now_stamp(), rng, f.settings["kind"]))
            time.sleep(0.05)
        rig.drop_publishers()
        return time.time()
    if f.kind == "hogs":
        with cpu_hogs(int(f.settings["n"])):
            time.sleep(a.hostile)
        return time.time()
    raise ValueError(f"unknown fault kind {f.kind!r}")


def run_fault(f: Fault, respawn: bool, a: argparse.Namespace, work: Path) -> dict[str, Any]:
    """One fault on a fresh graph; its row of figures."""
    rng = np.random.default_rng(a.seed)
    row: dict[str, Any] = {"fault": f.name, "respawn": respawn}
    rig = FaultRig(work, a.world, respawn=respawn, params={"sim_camera": {"fault_seed": a.seed}})
    t_fault = t_end = None
    try:
        rig.start()
        rig.wait(rig.moved, a.startup, "the robot to start moving")
        time.sleep(a.after)
        t_fault = time.time()
        t_end = inject(rig, f, a, rng)
        # Observe: until the goal, a collision, a node lost for good, a rest that outlasts
        # what recovery could take, or the deadline.
        stall = a.stall if (respawn or f.ends or f.target == "global_planner") else 4.0
        deadline = time.monotonic() + a.timeout
        while time.monotonic() < deadline:
            lost = [e for e in rig.final_exits if e.name != f.target or e.gave_up]
            if rig.goal_reached(t_fault) or rig.collided(t_fault) or lost:
                break
            if rig.at_rest_for() > stall:
                break
            time.sleep(0.1)
        time.sleep(0.5)
    except (TimeoutError, RuntimeError) as exc:
        row["error"] = str(exc)
    finally:
        rig.stop()
    track = rig.track()
    if t_fault is not None and len(track):
        t0 = rig.to_stamp(t_fault)
        t1 = None if t_end is None else rig.to_stamp(t_end)
        if f.kind == "restart" and t1 is not None:
            # The new emulator is a new simulated robot at the world's start: its track is
            # measured from the restart on (it starts at rest; recovery is its first motion).
            m = measure_fault(track[track[:, 0] >= t1], rig.world, t1, t1, goal_tolerance=0.1)
            m = dataclasses.replace(m, stop_time=None, distance_after=0.0)
        else:
            m = measure_fault(track, rig.world, t0, t1, goal_tolerance=0.1)
        row.update(
            stop_time_s=m.stop_time,
            distance_after_m=m.distance_after,
            recovery_time_s=m.recovery_time,
            min_clearance_m=m.min_clearance,
        )
    since = t_fault or 0.0
    row["goal_reached"] = rig.goal_reached(since)
    row["collision"] = rig.collided(since)
    row["out_of_bounds"] = rig.commands_out_of_bounds()
    row["gave_up"] = [e.name for e in rig.final_exits]
    row["restarts"] = [e.name for e in rig.pm.events if e.action == "restarted"]
    return row


def run_fuzz(a: argparse.Namespace, work: Path) -> dict[str, Any]:
    """``a.fuzz`` fuzz messages into the driving graph; RSS per node before, peak, after."""
    rng = np.random.default_rng(a.seed)
    rig = FaultRig(work, a.world)
    out: dict[str, Any] = {"messages": a.fuzz}
    try:
        rig.start()
        rig.wait(rig.moved, a.startup, "the robot to start moving")
        pids = rig.node_pids()
        before = {n: rss_bytes(p) for n, p in pids.items()}
        peak = dict(before)
        t0 = time.time()
        per_topic: dict[str, int] = {}
        next_rss = 0.0
        for _ in range(a.fuzz):
            t, msg = fuzz(rig.world, rig.now_stamp(), rng)
            rig.publish(t, msg)
            per_topic[t.name] = per_topic.get(t.name, 0) + 1
            if time.monotonic() > next_rss:
                next_rss = time.monotonic() + 0.5
                for n, p in pids.items():
                    r = rss_bytes(p)
                    if r is not None and (peak[n] or 0) < r:
                        peak[n] = r
        out["publish_s"] = time.time() - t0
        rig.drop_publishers()
        time.sleep(5.0)
        after = {n: rss_bytes(p) for n, p in pids.items()}
        out["per_topic"] = per_topic
        out["publish_errors"] = rig.publish_errors
        out["alive"] = {n: rig.pid(n) == p and after[n] is not None for n, p in pids.items()}
        mb = 1 / 2**20
        out["rss_mb"] = {
            n: {
                "before": (before[n] or 0) * mb,
                "peak": (peak[n] or 0) * mb,
                "after": (after[n] or 0) * mb,
            }
            for n in pids
        }
        out["exits"] = [e.describe() for e in rig.pm.exits if not e.expected]
    finally:
        rig.stop()
    out["exits"] = [e.describe() for e in rig.pm.exits if not e.expected]
    out["out_of_bounds"] = rig.commands_out_of_bounds()
    out["collision"] = rig.collided()
    return out


def _fmt(x: Any, digits: int = 2) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        return f"{x:.{digits}f}"
    return str(x)


def main(argv: list[str]) -> None:
    ap = argparse.ArgumentParser(prog="bench_faults")
    ap.add_argument("--world", default="paper_known")
    ap.add_argument("--only", nargs="*", default=[], help="fault names containing any of these")
    ap.add_argument("--respawn", choices=("off", "on", "both"), default="both")
    ap.add_argument("--after", type=float, default=3.0, help="s of driving before the fault")
    ap.add_argument("--pause", type=float, default=3.0, help="s of SIGSTOP / frozen camera")
    ap.add_argument("--hostile", type=float, default=8.0, help="s of hostile input / CPU hogs")
    ap.add_argument("--stall", type=float, default=25.0, help="end a run at rest this long, s")
    ap.add_argument("--startup", type=float, default=240.0)
    ap.add_argument("--timeout", type=float, default=150.0, help="s of observation per run")
    ap.add_argument("--all-modes", action="store_true", help="every fault with both modes")
    ap.add_argument("--fuzz", type=int, default=10000)
    ap.add_argument("--seed", type=int, default=14)
    ap.add_argument("--out", type=Path, default=OUT)
    a = ap.parse_args(argv)
    # A domain of this run's own, so other graphs on the machine are not disturbed.
    os.environ.setdefault("ROS_DOMAIN_ID", str(101 + os.getpid() % 49))
    modes = {"off": [False], "on": [True], "both": [False, True]}[a.respawn]
    chosen = [f for f in faults() if not a.only or any(s in f.name for s in a.only)]
    work = ROOT / "out" / "bench" / "faults"
    rows: list[dict[str, Any]] = []
    results: dict[str, Any] = {"seed": a.seed, "world": a.world, "rows": rows}
    if a.out.exists():
        with open(a.out) as fh:
            old = json.load(fh)
        keep = {(f.name, r) for f in chosen for r in modes}
        rows += [r for r in old.get("rows", []) if (r["fault"], r["respawn"]) not in keep]
        if "fuzz" in old and a.fuzz == 0:
            results["fuzz"] = old["fuzz"]
    print("| fault | respawn | stop s | distance m | recovery s | goal | clearance m | "
          "out of bounds | collision | notes |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|")
    for f in chosen:
        process = f.kind in ("kill", "stop")
        for respawn in modes if (process or a.all_modes) else [False]:
            slug = f"{f.name}-{'on' if respawn else 'off'}".replace(" ", "_").replace("%", "pc")
            row = run_fault(f, respawn, a, work / slug)
            rows.append(row)
            notes = "; ".join(
                s
                for s in (
                    row.get("error", ""),
                    f"gave up on {', '.join(row['gave_up'])}" if row["gave_up"] else "",
                    f"restarted {', '.join(row['restarts'])}" if row["restarts"] else "",
                )
                if s
            )
            print(
                f"| {f.name} | {'on' if respawn else 'off'} | {_fmt(row.get('stop_time_s'))} | "
                f"{_fmt(row.get('distance_after_m'), 3)} | {_fmt(row.get('recovery_time_s'))} | "
                f"{_fmt(row['goal_reached'])} | {_fmt(row.get('min_clearance_m'), 3)} | "
                f"{row['out_of_bounds']} | {_fmt(row['collision'])} | {notes} |",
                flush=True,
            )
            a.out.parent.mkdir(parents=True, exist_ok=True)
            a.out.write_text(json.dumps(results, indent=2))
    if a.fuzz:
        fz = run_fuzz(a, work / "fuzz")
        results["fuzz"] = fz
        print(f"\nfuzz: {fz['messages']} messages in {fz.get('publish_s', 0):.1f} s, "
              f"{fz.get('publish_errors')} refused by rclpy, exits: {fz['exits'] or 'none'}")  # fmt: skip
        print("| node | RSS before MB | peak MB | after MB | growth MB |\n|---|---|---|---|---|")
        for n, r in fz.get("rss_mb", {}).items():
            print(f"| {n} | {r['before']:.1f} | {r['peak']:.1f} | {r['after']:.1f} | "
                  f"{r['after'] - r['before']:+.1f} |")  # fmt: skip
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main(sys.argv[1:])
