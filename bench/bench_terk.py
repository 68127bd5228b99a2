"""Benchmark: latency from a ``wheel_speeds`` message to the Qwerk emulator's receipt of the
corresponding MotorCommand, through terk_bridge over DDS and ZeroC Ice on loopback.

Starts ``qwerk_emulator`` (with a command log) and ``terk_bridge`` as separate processes, then
publishes wheel-speed messages one at a time, each with a distinct speed, and waits for the
emulator to log the command carrying that speed. Latency = the emulator's wall-clock receipt
time minus the wall-clock publish time (same machine, same clock). For reference it also times
bare Ice ``execute`` round trips between a client and server in this process.

``python -m bench.bench_terk [--count N]``; prints a Markdown table, writes out/bench/terk.json.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from hierplan.runtime.env import workspace_env, workspace_root

ROOT = workspace_root()
PKG = "hierplan_terk_bridge"


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _start(
    exe: str, params: dict[str, Any], log: Path, env: dict[str, str]
) -> subprocess.Popen[bytes]:
    argv = [str(ROOT / "install" / PKG / "lib" / PKG / exe), "--ros-args"]
    for k, v in params.items():
        text = ("true" if v else "false") if isinstance(v, bool) else str(v)
        argv += ["-p", f"{k}:={text}"]
    return subprocess.Popen(
        argv,
        stdout=log.open("wb"),
        stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL,
        env=env,
        cwd=ROOT,
        start_new_session=True,
    )


def _stop(proc: subprocess.Popen[bytes]) -> None:
    for sig in (signal.SIGINT, signal.SIGKILL):
        if proc.poll() is not None:
            return
        proc.send_signal(sig)
        try:
            proc.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            continue


class _LogTail:
    """New complete JSON lines of the emulator's command log."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.offset = 0
        self.partial = ""

    def read(self) -> list[dict[str, Any]]:
        if not self.path.exists():
            return []
        with self.path.open() as f:
            f.seek(self.offset)
            text = f.read()
            self.offset = f.tell()
        text = self.partial + text
        lines = text.split("\n")
        self.partial = lines.pop()
        return [json.loads(x) for x in lines if x]


def _percentile(xs: list[float], q: float) -> float:
    s = sorted(xs)
    k = (len(s) - 1) * q
    lo = int(k)
    hi = min(lo + 1, len(s) - 1)
    return s[lo] + (s[hi] - s[lo]) * (k - lo)


def _ice_round_trips(n: int) -> list[float]:
    from hierplan.terk import DriveConfig, MotorClient, MotorServer, speed_command

    server = MotorServer(lambda *a: None, port=0)
    client = MotorClient(port=server.port, timeout=2.0)
    cfg = DriveConfig()
    out = []
    try:
        client.connect()
        for i in range(n):
            cmd = speed_command(cfg, 0.05 + 0.0001 * (i % 100), 0.1)
            t = time.perf_counter()
            client.execute(cmd)
            out.append(time.perf_counter() - t)
    finally:
        client.close()
        server.close()
    return out


def _bridge_latencies(count: int, workdir: Path) -> tuple[list[float], int]:
    import rclpy

    from hierplan.ros.qos import COMMAND
    from hierplan.terk import DriveConfig
    from hierplan_msgs.msg import WheelSpeeds

    env = workspace_env()
    env.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 80))
    os.environ["ROS_DOMAIN_ID"] = env["ROS_DOMAIN_ID"]
    port = _free_port()
    cmd_log = workdir / "commands.jsonl"
    emulator = _start(
        "qwerk_emulator", {"port": port, "command_log": cmd_log}, workdir / "emulator.log", env
    )
    bridge = _start(
        "terk_bridge",
        {"port": port, "rate": 20.0, "command_timeout": 1.0},
        workdir / "bridge.log",
        env,
    )
    rclpy.init()
    node = rclpy.create_node("bench_terk")
    pub = node.create_publisher(WheelSpeeds, "wheel_speeds", COMMAND)
    cfg = DriveConfig()
    tail = _LogTail(cmd_log)
    latencies: list[float] = []
    lost = 0
    try:
        deadline = time.monotonic() + 60.0
        while pub.get_subscription_count() == 0 or not cmd_log.exists():
            if time.monotonic() > deadline:
                raise RuntimeError(f"bridge/emulator did not come up; logs in {workdir}")
            rclpy.spin_once(node, timeout_sec=0.05)
        for i in range(count + 10):  # the first 10 warm up
            v = 0.02 + 0.001 * (i % 100)
            want = cfg.rim_to_ticks(v, "left")
            tail.read()  # discard what arrived before this publish
            t_pub = time.time()
            pub.publish(WheelSpeeds(left=v, right=v))
            got = None
            end = time.monotonic() + 1.0
            while got is None and time.monotonic() < end:
                for e in tail.read():
                    if e.get("velocities", [None])[0] == want and e["t"] >= t_pub:
                        got = e["t"]
                        break
                else:
                    time.sleep(0.0005)
            if i >= 10:
                if got is None:
                    lost += 1
                else:
                    latencies.append(got - t_pub)
            time.sleep(0.01)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        _stop(bridge)
        _stop(emulator)
    return latencies, lost


def main(argv: list[str]) -> None:
    """Run the benchmark (see the module docstring)."""
    ap = argparse.ArgumentParser(prog="bench_terk", description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=300, help="wheel_speeds messages to time")
    args = ap.parse_args(argv)

    ice = _ice_round_trips(1000)
    with tempfile.TemporaryDirectory(prefix="bench_terk_") as tmp:
        lat, lost = _bridge_latencies(args.count, Path(tmp))
    if not lat:
        print("no wheel_speeds message reached the emulator", file=sys.stderr)
        raise SystemExit(1)

    def ms(x: float) -> float:
        return round(1000.0 * x, 3)

    rows = [
        {
            "path": "wheel_speeds -> terk_bridge -> Ice -> qwerk_emulator",
            "n": len(lat),
            "lost": lost,
            "p50_ms": ms(statistics.median(lat)),
            "p99_ms": ms(_percentile(lat, 0.99)),
            "max_ms": ms(max(lat)),
        },
        {
            "path": "bare Ice execute round trip (in-process client/server)",
            "n": len(ice),
            "lost": 0,
            "p50_ms": ms(statistics.median(ice)),
            "p99_ms": ms(_percentile(ice, 0.99)),
            "max_ms": ms(max(ice)),
        },
    ]
    print("| path | n | lost | p50 (ms) | p99 (ms) | max (ms) |")
    print("|---|---:|---:|---:|---:|---:|")
    for r in rows:
        print(
            f"| {r['path']} | {r['n']} | {r['lost']} | {r['p50_ms']} | {r['p99_ms']} | {r['max_ms']} |"
        )
    out = ROOT / "out" / "bench"
    out.mkdir(parents=True, exist_ok=True)
    result = {
        "benchmark": "terk",
        "cpus": os.cpu_count(),
        "load_avg_1min": os.getloadavg()[0],
        "rows": rows,
    }
    (out / "terk.json").write_text(json.dumps(result, indent=2) + "\n")
    print(
        f"\nload average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs; wrote {out / 'terk.json'}"
    )


if __name__ == "__main__":
    main(sys.argv[1:])
