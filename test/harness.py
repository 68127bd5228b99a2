"""A small multi-process test harness for hierplan nodes (no launch_testing).

- :class:`NodeProcess` starts one executable (a colcon-installed node or any command) with the
  workspace environment, its stdout and stderr going to a log file.
- :class:`Graph` owns several of them and stops them all cleanly (SIGINT, then SIGTERM, then
  SIGKILL), reporting any that died early.
- :class:`Probe` is an rclpy node on a private Context in the test process that waits for
  topics and collects messages.
- The ``graph`` fixture (see ``test/ros/conftest.py``) keeps every process's log under
  ``test-logs/<test>/`` when the test fails.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from hierplan.runtime.env import workspace_env, workspace_root

__all__ = ["Graph", "NodeProcess", "Probe", "node_executable"]

ROOT = workspace_root()


def node_executable(package: str, executable: str) -> Path:
    """Where colcon installed ``ros2 run <package> <executable>``: install/<pkg>/lib/<pkg>/<exe>."""
    path = ROOT / "install" / package / "lib" / package / executable
    if not path.exists():
        raise FileNotFoundError(f"{path} not found: run 'make setup' (colcon build) first")
    return path


class NodeProcess:
    """One child process with its own log file."""

    def __init__(
        self,
        name: str,
        argv: Sequence[str | os.PathLike[str]],
        log_dir: Path,
        env: dict[str, str] | None = None,
    ) -> None:
        self.name = name
        self.argv = [str(a) for a in argv]
        self.log_path = log_dir / f"{name}.log"
        log_dir.mkdir(parents=True, exist_ok=True)
        self._log = self.log_path.open("wb")
        full_env = workspace_env(env if env is not None else os.environ)
        full_env["PYTHONUNBUFFERED"] = "1"
        self.proc = subprocess.Popen(
            self.argv,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=full_env,
            cwd=ROOT,
            start_new_session=True,
        )

    @property
    def running(self) -> bool:
        return self.proc.poll() is None

    def log(self) -> str:
        """Everything the process printed so far."""
        if not self._log.closed:  # stop() closes it; the failure report reads it afterwards
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def signal(self, sig: int) -> None:
        if self.running:
            self.proc.send_signal(sig)

    def stop(self, timeout: float = 5.0) -> int | None:
        """Stop with SIGINT, escalating to SIGTERM and SIGKILL; return the exit code."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if not self.running:
                break
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                continue
        self._log.close()
        return self.proc.returncode


class Graph:
    """A set of node processes started for one test."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        self.nodes: dict[str, NodeProcess] = {}

    def start(
        self,
        name: str,
        argv: Sequence[str | os.PathLike[str]],
        env: dict[str, str] | None = None,
    ) -> NodeProcess:
        """Start a process; ``name`` labels its log."""
        if name in self.nodes:
            raise ValueError(f"a process named {name!r} is already running")
        node = NodeProcess(name, argv, self.log_dir, env)
        self.nodes[name] = node
        return node

    def start_node(
        self,
        name: str,
        package: str,
        executable: str,
        params: dict[str, Any] | None = None,
        remaps: dict[str, str] | None = None,
        env: dict[str, str] | None = None,
    ) -> NodeProcess:
        """Start a colcon-installed node as ``ros2 run`` would, with ``--ros-args`` options."""
        argv: list[str | os.PathLike[str]] = [node_executable(package, executable), "--ros-args"]
        argv += ["-r", f"__node:={name}"]
        for key, value in (params or {}).items():
            argv += ["-p", f"{key}:={_param_text(value)}"]
        for src, dst in (remaps or {}).items():
            argv += ["-r", f"{src}:={dst}"]
        return self.start(name, argv, env)

    def python(
        self,
        name: str,
        script: str | os.PathLike[str],
        *args: str,
        env: dict[str, str] | None = None,
    ) -> NodeProcess:
        """Start a Python script with the venv interpreter."""
        return self.start(name, [sys.executable, str(script), *args], env)

    def dead(self) -> list[str]:
        """Names of processes that have exited."""
        return [n for n, p in self.nodes.items() if not p.running]

    def stop(self) -> dict[str, int | None]:
        """Stop every process (in reverse start order); return their exit codes."""
        return {n: p.stop() for n, p in reversed(list(self.nodes.items()))}


def _param_text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list | tuple):
        return "[" + ",".join(_param_text(v) for v in value) + "]"
    return str(value)


class Probe:
    """An rclpy node on a private Context, for waiting on and collecting topics."""

    def __init__(self, name: str = "test_probe") -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received: dict[str, list[Any]] = {}

    def subscribe(self, topic: str, msg_type: Any, qos: Any = 10) -> list[Any]:
        """Subscribe and return the (live) list that receives the messages."""
        box: list[Any] = self.received.setdefault(topic, [])
        self.node.create_subscription(msg_type, topic, box.append, qos)
        return box

    def spin_until(self, done: Callable[[], bool], timeout: float, what: str = "condition") -> None:
        """Spin until ``done()`` is true; raise TimeoutError naming ``what`` otherwise."""
        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out after {timeout:.1f} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.05)

    def wait_for_publisher(self, topic: str, timeout: float = 20.0) -> None:
        """Wait until some process publishes ``topic`` (fully qualified name)."""
        self.spin_until(
            lambda: self.node.count_publishers(topic) > 0, timeout, f"a publisher on {topic}"
        )

    def collect(
        self, topic: str, msg_type: Any, count: int, timeout: float, qos: Any = 10
    ) -> list[Any]:
        """Subscribe to ``topic`` and return once ``count`` messages have arrived."""
        box = self.subscribe(topic, msg_type, qos)
        self.spin_until(lambda: len(box) >= count, timeout, f"{count} messages on {topic}")
        return box

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
