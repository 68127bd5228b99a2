"""The fault rig: the real node graph with a monitor, fault injection and hostile publishers.

:class:`FaultRig` starts the six node processes exactly as ``hierplan up`` does
(:func:`hierplan.runtime.graph.scenario_graph` under a
:class:`~hierplan.runtime.procman.ProcessManager`, ``--respawn``'s policy when asked), publishes
the world's goal, and records on its own DDS participant (a private rclpy ``Context``) the
ground truth and every ``planner_status``; the emulator writes every Ice command it receives
to a JSON-lines log. It injects faults: signals to a node's process, an emulator restart, the
sim camera's fault parameters, hostile publishers, CPU hogs. ``bench/bench_faults.py`` and
``test/ros/test_faults.py`` drive it. Times are wall-clock seconds (``time.time()``) unless
said otherwise; :meth:`FaultRig.track` returns the ground truth on the emulator's stamps, and
:meth:`FaultRig.to_stamp` moves a wall time onto them.
"""

from __future__ import annotations

import contextlib
import json
import math
import multiprocessing
import os
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from hierplan.faults import REST_SPEED
from hierplan.ros.fuzz import SUBSCRIBED, Topic
from hierplan.ros.qos import LATCHED, POSE, STATUS
from hierplan.runtime.graph import GraphConfig, resolve_world, scenario_graph
from hierplan.runtime.procman import NodeExit, ProcessManager
from hierplan.runtime.supervise import RespawnPolicy

__all__ = ["FaultRig", "cpu_hogs", "rss_bytes"]

GOAL_REACHED = 7
COLLISION = 8


def rss_bytes(pid: int) -> int | None:
    """Resident set size of process ``pid`` (``VmRSS`` of ``/proc/PID/status``), bytes;
    ``None`` when the process is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def _spin_forever() -> None:  # pragma: no cover - runs in a child process
    os.nice(0)
    x = 0
    while True:
        x = (x * 1103515245 + 12345) & 0xFFFFFFFF


@contextlib.contextmanager
def cpu_hogs(n: int = 2) -> Any:
    """``n`` busy processes (one core each, same priority as the graph) while the block runs."""
    ctx = multiprocessing.get_context("spawn")
    procs = [ctx.Process(target=_spin_forever, daemon=True) for _ in range(n)]
    for p in procs:
        p.start()
    try:
        yield procs
    finally:
        for p in procs:
            p.kill()
            p.join(timeout=5.0)


class FaultRig:
    """One run of the graph under faults (see the module docstring).

    ``work``: directory for logs and the command log; ``world``: bundled name or path (needs a
    goal); ``respawn``: supervise with ``policy`` (``hierplan up --respawn``'s when ``None``);
    ``params``: extra node parameters; ``time_scale`` as ``up``'s; ``safety_filter``: run the
    graph with the safety_filter node.
    """

    def __init__(
        self,
        work: Path,
        world: str = "paper_known",
        respawn: bool = False,
        params: dict[str, dict[str, Any]] | None = None,
        time_scale: float = 1.0,
        policy: RespawnPolicy | None = None,
        safety_filter: bool = False,
    ) -> None:
        from hierplan.cli.commands.up import respawn_policy

        self.work = work
        work.mkdir(parents=True, exist_ok=True)
        self.world_arg, self.world = resolve_world(world, False)
        self.command_log = work / "commands.jsonl"
        merged: dict[str, dict[str, Any]] = {n: dict(p) for n, p in (params or {}).items()}
        merged.setdefault("qwerk_emulator", {})["command_log"] = str(self.command_log)
        self.specs = scenario_graph(
            GraphConfig(world, time_scale=time_scale, params=merged, safety_filter=safety_filter)
        )
        self.time_scale = time_scale
        if respawn and policy is None:
            policy = respawn_policy()
        self.pm = ProcessManager(
            log_dir=work / "logs", sink=None, respawn=policy if respawn else None
        )
        self._lock = threading.Lock()
        self._pm_lock = threading.Lock()
        self._gt: list[tuple[float, float, float, float, float]] = []  # stamp, x, y, th, recv
        self.statuses: list[tuple[float, str, int, str]] = []  # recv, node, code, message
        self.final_exits: list[NodeExit] = []
        self.last_motion = time.time()
        self.publish_errors = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._publishers: dict[str, Any] = {}
        self.context: Any = None
        self.node: Any = None

    # ------------------------------------------------------------------ life cycle
    def start(self) -> None:
        """Start the monitor, then the graph, and publish the goal (latched)."""
        import rclpy
        from geometry_msgs.msg import PoseStamped
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        from hierplan_msgs.msg import PlannerStatus

        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("fault_monitor", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.node.create_subscription(PoseStamped, "ground_truth_pose", self._on_gt, POSE)
        self.node.create_subscription(PlannerStatus, "planner_status", self._on_status, STATUS)
        goal = PoseStamped()
        goal.header.frame_id = "map"
        goal.header.stamp = self.node.get_clock().now().to_msg()
        goal.pose.position.x, goal.pose.position.y = map(float, self.world.goal)
        goal.pose.orientation.w = 1.0
        self._goal_pub = self.node.create_publisher(PoseStamped, "goal_pose", LATCHED)
        self._goal_pub.publish(goal)
        self._thread = threading.Thread(target=self._spin, name="fault-monitor", daemon=True)
        self._thread.start()
        with self._pm_lock:
            self.pm.start_all(self.specs)

    def _spin(self) -> None:
        next_supervise = 0.0
        while not self._stop.is_set():
            try:
                self.executor.spin_once(timeout_sec=0.02)
            except Exception:  # the context is shutting down
                if self._stop.is_set():
                    return
                raise
            now = time.monotonic()
            if now >= next_supervise:
                next_supervise = now + 0.1
                with self._pm_lock:
                    final = self.pm.supervise()
                self.final_exits += final

    def stop(self) -> None:
        """Stop the graph (in the manager's stop order) and the monitor. Idempotent."""
        with self._pm_lock:
            self.pm.stop()
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        if self.context is not None:
            import rclpy

            with contextlib.suppress(Exception):
                self.executor.shutdown()
                self.node.destroy_node()
            rclpy.try_shutdown(context=self.context)
            self.context = None

    def __enter__(self) -> FaultRig:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ------------------------------------------------------------------ monitor
    def _on_gt(self, msg: Any) -> None:
        q = msg.pose.orientation
        th = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        now = time.time()
        row = (t, msg.pose.position.x, msg.pose.position.y, th, now)
        with self._lock:
            if self._gt and "ground_truth_pose" in self._publishers:
                # While this process itself publishes hostile ground truth, keep only samples
                # that continue the emulator's track (newer, finite, within 5 cm).
                p = self._gt[-1]
                if not (
                    all(math.isfinite(v) for v in row[:4])
                    and msg.header.frame_id == "map"
                    and 0.0 < t - p[0] < 1.0
                    and math.hypot(row[1] - p[1], row[2] - p[2]) < 0.05
                ):
                    return
            if self._gt:
                p = self._gt[-1]
                dt = t - p[0]
                half = 0.5 * self.world.robot.wheel_separation
                dth = abs(math.remainder(th - p[3], math.tau))
                if dt > 0 and (math.hypot(row[1] - p[1], row[2] - p[2]) + dth * half) / dt >= (
                    REST_SPEED
                ):
                    self.last_motion = now
            self._gt.append(row)

    def _on_status(self, msg: Any) -> None:
        with self._lock:
            self.statuses.append((time.time(), str(msg.node), int(msg.code), str(msg.message)))

    def track(self) -> np.ndarray:
        """The ground truth so far: n x 4 (stamp s, x m, y m, theta rad), in arrival order."""
        with self._lock:
            return np.array([g[:4] for g in self._gt], dtype=np.float64).reshape(-1, 4)

    def to_stamp(self, t_wall: float) -> float:
        """``t_wall`` (``time.time()``) on the ground truth's stamp clock: shifted by the median
        stamp - arrival offset of the last 50 samples that arrived before it."""
        rows: list[tuple[float, float, float, float, float]] = []
        with self._lock:
            for g in reversed(self._gt):  # newest first: the wanted ones are near the end
                if g[4] <= t_wall:
                    rows.append(g)
                    if len(rows) == 50:
                        break
            rows = rows or self._gt[:50]
        if not rows:
            return t_wall
        offset = float(np.median([g[0] - g[4] for g in rows]))
        return t_wall + offset

    def distance_travelled(self) -> float:
        """Path length of the ground truth so far, m."""
        a = self.track()
        return float(np.hypot(*np.diff(a[:, 1:3], axis=0).T).sum()) if len(a) > 1 else 0.0

    def status_since(self, t_wall: float, node: str = "", codes: tuple[int, ...] = ()) -> list[Any]:
        """The statuses that arrived after ``t_wall``, of ``node`` (suffix) and ``codes``."""
        with self._lock:
            return [
                s
                for s in self.statuses
                if s[0] >= t_wall and s[1].endswith(node) and (not codes or s[2] in codes)
            ]

    def goal_reached(self, since: float = 0.0) -> bool:
        """Whether the rhc_planner reported GOAL_REACHED after ``since`` (wall s)."""
        return bool(self.status_since(since, "rhc_planner", (GOAL_REACHED,)))

    def collided(self, since: float = 0.0) -> bool:
        """Whether the emulator reported COLLISION after ``since`` (wall s)."""
        return bool(self.status_since(since, "qwerk_emulator", (COLLISION,)))

    def commands(self) -> list[dict[str, Any]]:
        """Every command the emulator received so far (its command log)."""
        if not self.command_log.exists():
            return []
        out = []
        for line in self.command_log.read_text().splitlines():
            with contextlib.suppress(json.JSONDecodeError):
                out.append(json.loads(line))
        return out

    def commands_out_of_bounds(self) -> int:
        """Commands that reached the emulator out of its range (it refused to apply them)."""
        return sum(1 for c in self.commands() if c.get("problems"))

    # ------------------------------------------------------------------ waiting
    def wait(self, done: Callable[[], bool], timeout: float, what: str) -> None:
        """Poll ``done`` until true; ``TimeoutError`` naming ``what`` after ``timeout`` s, or
        ``RuntimeError`` when a node died for good (the supervisor gave up, or no respawn)."""
        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out after {timeout:.0f} s waiting for {what}")
            time.sleep(0.05)

    def moved(self, distance: float = 0.02) -> bool:
        """Whether the robot is more than ``distance`` m from its first ground-truth pose."""
        with self._lock:
            if not self._gt:
                return False
            x0, y0 = self._gt[0][1:3]
            x, y = self._gt[-1][1:3]
        return math.hypot(x - x0, y - y0) > distance

    def at_rest_for(self) -> float:
        """How long (wall s) no ground-truth interval was at or above the rest speed."""
        return time.time() - self.last_motion

    # ------------------------------------------------------------------ faults
    def pid(self, name: str) -> int:
        """The process id of node ``name`` (its current process)."""
        with self._pm_lock:
            return int(self.pm.children[name].proc.pid)

    def signal(self, name: str, sig: int) -> None:
        """Send ``sig`` to node ``name``'s process."""
        with contextlib.suppress(ProcessLookupError):
            os.kill(self.pid(name), sig)

    def restart(self, name: str, timeout: float = 10.0) -> None:
        """SIGKILL node ``name`` and start it again with the same arguments (not the respawn
        policy: for the emulator, which the policy never restarts)."""
        with self._pm_lock:
            child = self.pm.children[name]
            with contextlib.suppress(ProcessLookupError):
                child.proc.kill()
            child.proc.wait(timeout=timeout)
            self.pm.poll()  # reported here, so the supervisor does not see the death
            self.pm.restart(name)

    def set_camera(self, timeout: float = 10.0, **values: Any) -> None:
        """Set sim_camera's fault parameters (``drop_rate``, ``delay``, ``freeze``) at run time.
        Raises ``RuntimeError`` when the node refuses them or does not answer."""
        from rcl_interfaces.srv import SetParameters  # type: ignore[import-untyped]
        from rclpy.parameter import Parameter

        client = self.node.create_client(SetParameters, "/sim_camera/set_parameters")
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise RuntimeError("sim_camera's set_parameters service is not there")
            req = SetParameters.Request()
            req.parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
            fut = client.call_async(req)
            deadline = time.monotonic() + timeout
            while not fut.done():
                if time.monotonic() > deadline:
                    raise RuntimeError("sim_camera did not answer set_parameters")
                time.sleep(0.02)
            bad = [r.reason for r in fut.result().results if not r.successful]
            if bad:
                raise RuntimeError(f"sim_camera refused {values}: {bad}")
        finally:
            self.node.destroy_client(client)

    def publisher(self, topic: Topic) -> Any:
        """This process's (foreign) publisher on ``topic``, created once."""
        if topic.name not in self._publishers:
            self._publishers[topic.name] = self.node.create_publisher(
                topic.msg_type(), topic.name, topic.qos
            )
        return self._publishers[topic.name]

    def drop_publishers(self) -> None:
        """Destroy every foreign publisher (hostile input ends)."""
        for pub in self._publishers.values():
            self.node.destroy_publisher(pub)
        self._publishers.clear()

    def publish(self, topic: Topic, msg: Any) -> bool:
        """Publish ``msg`` on ``topic`` from the foreign publisher; False when rclpy refused
        to serialise it (counted in ``publish_errors``)."""
        try:
            self.publisher(topic).publish(msg)
        except Exception:  # e.g. a string rclpy will not convert
            self.publish_errors += 1
            return False
        return True

    def now_stamp(self) -> float:
        """The graph's clock now, s (wall time at time scale 1; the track's stamps)."""
        return self.to_stamp(time.time())

    def node_pids(self) -> dict[str, int]:
        """Every node's current process id."""
        with self._pm_lock:
            return {n: int(c.proc.pid) for n, c in self.pm.children.items()}


def topic(name: str) -> Topic:
    """The :data:`~hierplan.ros.fuzz.SUBSCRIBED` entry called ``name``."""
    return next(t for t in SUBSCRIBED if t.name == name)
