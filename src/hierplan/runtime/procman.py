"""A small process manager for a graph of node processes (hierplan has no launch wheel).

:class:`ProcessManager` starts each :class:`NodeSpec` as its own process group with the
workspace environment (:func:`hierplan.runtime.env.workspace_env`), forwards every line the
child prints to a sink with a ``[name]`` prefix (coloured on a terminal) and, when asked, to a
per-node log file, notices a child that exits on its own (:class:`NodeExit` with the exit code
and its last lines), and stops the graph in stop groups: every node of a group gets SIGINT, then
after a grace period SIGTERM, then SIGKILL; the next group starts only when the previous one is
gone. The graph puts the planners first, the TeRK bridge after them (its shutdown hook sends
MotorOff over Ice) and the Qwerk emulator last (it must still be serving when MotorOff arrives).

Children run in their own session, so a Ctrl-C in the terminal reaches only the manager, which
then stops them in that order instead of letting them all die at once.

With a :class:`~hierplan.runtime.supervise.RespawnPolicy` the manager supervises: a node that
dies is started again with the same :class:`NodeSpec` after the policy's backoff, its log file
continued; each death, restart and give-up is said to the sink and kept in ``events``; only a
death the policy gives up on is returned to the caller, who then stops the graph.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import IO, Any, TextIO

from hierplan.runtime.env import workspace_env, workspace_root
from hierplan.runtime.errors import ExecutableMissingError, ProcessManagerError
from hierplan.runtime.supervise import RespawnEvent, RespawnPolicy

__all__ = [
    "NodeExit",
    "NodeSpec",
    "ProcessManager",
    "missing_executables",
    "node_executable",
    "param_text",
    "ros_node_spec",
]

#: ANSI colours cycled over the nodes' prefixes.
_COLOURS = ("\033[36m", "\033[32m", "\033[33m", "\033[35m", "\033[34m", "\033[91m", "\033[96m")
_RESET = "\033[0m"


@dataclass(frozen=True)
class NodeSpec:
    """One process of the graph.

    ``argv`` is the full command line; ``stop_group`` orders the shutdown (lower groups are
    stopped first, nodes of one group together); ``package``/``executable`` name the colcon
    executable when the node is a ROS node (for the "not built" message).
    """

    name: str
    argv: tuple[str, ...]
    stop_group: int = 0
    package: str = ""
    executable: str = ""
    env: Mapping[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class NodeExit:
    """A node that exited: its name, exit code (negative = killed by that signal), last lines;
    ``expected`` when the manager stopped it; ``gave_up`` the supervisor's reason for not
    restarting it (empty without supervision)."""

    name: str
    returncode: int
    last_lines: tuple[str, ...]
    expected: bool
    gave_up: str = ""

    def describe(self) -> str:
        """A one-paragraph report: which node, how it ended, and what it printed last."""
        if self.returncode < 0:
            try:
                how = f"killed by {signal.Signals(-self.returncode).name}"
            except ValueError:
                how = f"killed by signal {-self.returncode}"
        else:
            how = f"exit code {self.returncode}"
        text = f"node {self.name!r} died ({how})"
        if self.gave_up:
            text += f"; not restarted: {self.gave_up}"
        if self.last_lines:
            text += "; its last lines:\n" + "\n".join(f"    {line}" for line in self.last_lines)
        return text


def node_executable(package: str, executable: str, root: Path | None = None) -> Path:
    """Where colcon installs ``ros2 run <package> <executable>``: install/<pkg>/lib/<pkg>/<exe>."""
    return (root or workspace_root()) / "install" / package / "lib" / package / executable


def param_text(value: Any) -> str:
    """A parameter value as ``--ros-args -p name:=TEXT`` expects it (YAML scalars / lists)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list | tuple):
        return "[" + ",".join(param_text(v) for v in value) + "]"
    if isinstance(value, float):
        # repr keeps full precision and always has a '.' or exponent, so it stays a double.
        return repr(value)
    return str(value)


def ros_node_spec(
    name: str,
    package: str,
    executable: str,
    params: Mapping[str, Any] | None = None,
    remaps: Mapping[str, str] | None = None,
    stop_group: int = 0,
    root: Path | None = None,
) -> NodeSpec:
    """A colcon-installed node started as ``ros2 run`` would, with ``--ros-args`` options."""
    argv = [str(node_executable(package, executable, root)), "--ros-args", "-r", f"__node:={name}"]
    for key, value in (params or {}).items():
        argv += ["-p", f"{key}:={param_text(value)}"]
    for src, dst in (remaps or {}).items():
        argv += ["-r", f"{src}:={dst}"]
    return NodeSpec(name, tuple(argv), stop_group, package, executable)


def missing_executables(specs: Iterable[NodeSpec], root: Path | None = None) -> list[NodeSpec]:
    """The ROS node specs whose colcon executable does not exist (not built yet)."""
    return [
        s
        for s in specs
        if s.package and not node_executable(s.package, s.executable, root).exists()
    ]


class _Child:
    """One running process, its reader thread, log file and last lines."""

    def __init__(
        self,
        spec: NodeSpec,
        proc: subprocess.Popen[bytes],
        log: IO[bytes] | None,
        emit: Callable[[str, str], None],
        keep_lines: int,
    ) -> None:
        self.spec = spec
        self.proc = proc
        self.log = log
        self.last: collections.deque[str] = collections.deque(maxlen=keep_lines)
        self.stopping = False
        self.reported = False
        self._emit = emit
        self.reader = threading.Thread(target=self._pump, name=f"out-{spec.name}", daemon=True)
        self.reader.start()

    def _pump(self) -> None:
        assert self.proc.stdout is not None
        for raw in iter(self.proc.stdout.readline, b""):
            if self.log is not None:
                self.log.write(raw)
                self.log.flush()
            line = raw.decode("utf-8", errors="replace").rstrip("\r\n")
            self.last.append(line)
            self._emit(self.spec.name, line)
        self.proc.stdout.close()


class ProcessManager:
    """Starts, watches and stops a set of node processes.

    ``sink`` receives every forwarded line (default stdout; ``None`` = forward nothing, only
    log); ``log_dir`` (optional) gets ``<name>.log`` per node; ``grace`` is how long (s) each of
    SIGINT and SIGTERM may take before escalating; ``respawn`` (optional) restarts nodes that
    die (see the module docstring). Use as a context manager to stop on exit.
    """

    def __init__(
        self,
        log_dir: Path | None = None,
        sink: TextIO | None = sys.stdout,
        colour: bool | None = None,
        grace: float = 5.0,
        keep_lines: int = 20,
        base_env: Mapping[str, str] | None = None,
        respawn: RespawnPolicy | None = None,
    ) -> None:
        self.log_dir = log_dir
        self.sink = sink
        if colour is None:
            colour = sink is not None and hasattr(sink, "isatty") and sink.isatty()
        self.colour = colour
        self.grace = grace
        self.keep_lines = keep_lines
        self.base_env = dict(os.environ if base_env is None else base_env)
        self.children: dict[str, _Child] = {}
        self.exits: list[NodeExit] = []
        self._out_lock = threading.Lock()
        self._stop_requested = threading.Event()
        self._width = 8
        self.respawn = respawn
        #: Every death, restart and give-up under supervision, in order.
        self.events: list[RespawnEvent] = []
        self._pending: dict[str, tuple[float, NodeExit]] = {}  # name -> (due, its death)
        self._stopped = False
        self._t0 = time.monotonic()

    # ----------------------------------------------------------------- output
    def _prefix(self, name: str) -> str:
        names = list(self.children)
        idx = names.index(name) if name in names else len(names)
        text = f"[{name}]".ljust(self._width + 2)
        if self.colour:
            return f"{_COLOURS[idx % len(_COLOURS)]}{text}{_RESET}"
        return text

    def _emit(self, name: str, line: str) -> None:
        if self.sink is None:
            return
        with self._out_lock:
            self.sink.write(f"{self._prefix(name)} {line}\n")
            self.sink.flush()

    def say(self, text: str) -> None:
        """Print a manager message to the sink (prefixed ``[procman]``), serialised with nodes."""
        if self.sink is None:
            return
        with self._out_lock:
            for line in text.splitlines() or [""]:
                self.sink.write(f"{'[procman]'.ljust(self._width + 2)} {line}\n")
            self.sink.flush()

    # ----------------------------------------------------------------- start
    def start(self, spec: NodeSpec) -> None:
        """Start one node.

        Raises :class:`ExecutableMissingError` when its executable does not exist and
        :class:`ProcessManagerError` for a duplicate name or a failed ``exec``.
        """
        if spec.name in self.children:
            raise ProcessManagerError(f"a node named {spec.name!r} is already running")
        if spec.package:
            missing = missing_executables([spec])
            if missing:
                raise ExecutableMissingError(missing)
        self.children[spec.name] = self._spawn(spec, append=False)

    def _spawn(self, spec: NodeSpec, append: bool) -> _Child:
        env = workspace_env(self.base_env)
        env.update(spec.env)
        # Line-by-line forwarding needs the children's Python not to block-buffer a pipe.
        env["PYTHONUNBUFFERED"] = "1"
        env.setdefault("RCUTILS_LOGGING_BUFFERED_STREAM", "0")
        log: IO[bytes] | None = None
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            log = (self.log_dir / f"{spec.name}.log").open("ab" if append else "wb")
        try:
            proc = subprocess.Popen(
                list(spec.argv),
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                env=env,
                cwd=workspace_root(),
                start_new_session=True,
            )
        except OSError as exc:
            if log is not None:
                log.close()
            raise ProcessManagerError(f"cannot start node {spec.name!r}: {exc}") from exc
        self._width = max(self._width, len(spec.name))
        return _Child(spec, proc, log, self._emit, self.keep_lines)

    def start_all(self, specs: Sequence[NodeSpec]) -> None:
        """Start every node in order; stops the ones already started if one cannot start.

        Raises :class:`ExecutableMissingError` (before starting anything) when any executable
        is missing, naming all of them.
        """
        missing = missing_executables(specs)
        if missing:
            raise ExecutableMissingError(missing)
        try:
            for spec in specs:
                self.start(spec)
        except BaseException:
            self.stop()
            raise

    # ----------------------------------------------------------------- watch
    def running(self) -> list[str]:
        """Names of the nodes still running."""
        return [n for n, c in self.children.items() if c.proc.poll() is None]

    def poll(self) -> list[NodeExit]:
        """Nodes that exited since the last call (each reported once), in start order."""
        new: list[NodeExit] = []
        for child in self.children.values():
            if child.reported:
                continue
            code = child.proc.poll()
            if code is None:
                continue
            # Let the reader drain the pipe so the report has the node's final words.
            child.reader.join(timeout=2.0)
            child.reported = True
            ex = NodeExit(child.spec.name, code, tuple(child.last), child.stopping)
            self.exits.append(ex)
            new.append(ex)
        return new

    @property
    def pending_restarts(self) -> list[str]:
        """Names of dead nodes waiting for their restart."""
        return list(self._pending)

    def supervise(self) -> list[NodeExit]:
        """Poll the nodes and apply the respawn policy: schedule restarts of the nodes that
        died, start the ones whose backoff has passed. Returns the unexpected exits that stay
        final (all of them without a policy; with one, those it gave up on), in start order.
        Nothing is restarted once a stop was requested or :meth:`stop` ran."""
        final: list[NodeExit] = []
        now = time.monotonic()
        for ex in self.poll():
            if ex.expected:
                continue
            if self.respawn is None or self._stopped or self._stop_requested.is_set():
                final.append(ex)
                continue
            decision = self.respawn.on_exit(ex.name, ex.returncode, now)
            if decision.delay is None:
                gone = dataclasses.replace(ex, gave_up=decision.reason)
                self._event(ex.name, "give_up", decision.reason, returncode=ex.returncode)
                final.append(gone)
                continue
            self._event(
                ex.name,
                "restart",
                decision.reason,
                returncode=ex.returncode,
                delay=decision.delay,
            )
            self.say(
                f"{ex.describe()}\nrestarting {ex.name} in {decision.delay:g} s ({decision.reason})"
            )
            self._pending[ex.name] = (now + decision.delay, ex)
        if not (self._stopped or self._stop_requested.is_set()):
            for name, (due, ex) in list(self._pending.items()):
                if now < due:
                    continue
                del self._pending[name]
                try:
                    self._restart(name)
                except ProcessManagerError as exc:
                    reason = str(exc)
                    self._event(name, "give_up", reason, returncode=ex.returncode)
                    final.append(dataclasses.replace(ex, gave_up=reason))
        return final

    def restart(self, name: str) -> None:
        """Start node ``name`` again with its :class:`NodeSpec`, its log continued (a node the
        caller stopped on purpose, e.g. the fault suite's emulator restart). Raises
        ``KeyError`` for an unknown name and :class:`ProcessManagerError` when it cannot start."""
        self._restart(name)

    def _restart(self, name: str) -> None:
        old = self.children[name]
        old.reader.join(timeout=2.0)
        if old.log is not None and not old.log.closed:
            old.log.write(f"--- procman: restarting {name} ---\n".encode())
            old.log.close()
        child = self._spawn(old.spec, append=True)
        self.children[name] = child
        self._event(name, "restarted", "same arguments", pid=child.proc.pid)
        self.say(f"restarted {name} (pid {child.proc.pid})")

    def _event(self, name: str, action: str, reason: str, **extra: Any) -> None:
        at = round(time.monotonic() - self._t0, 3)
        self.events.append(RespawnEvent(name, action, at, reason, **extra))

    def request_stop(self) -> None:
        """Ask :meth:`wait` to return (safe from a signal handler or another thread)."""
        self._stop_requested.set()

    @property
    def stop_requested(self) -> bool:
        """Whether :meth:`request_stop` was called (e.g. by Ctrl-C)."""
        return self._stop_requested.is_set()

    def wait(
        self,
        timeout: float | None = None,
        until: Callable[[], bool] | None = None,
        period: float = 0.1,
    ) -> NodeExit | None:
        """Block until a node dies (returns its :class:`NodeExit`), a stop is requested,
        ``until()`` is true or ``timeout`` (s) passes (these return ``None``). Under a respawn
        policy a death it restarts does not end the wait (see :meth:`supervise`)."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            died = self.supervise()
            if died:
                return died[0]
            if self._stop_requested.is_set() or (until is not None and until()):
                return None
            if deadline is not None and time.monotonic() >= deadline:
                return None
            self._stop_requested.wait(period)

    def install_signal_handlers(self) -> Callable[[], None]:
        """Make SIGINT and SIGTERM call :meth:`request_stop`; returns a function restoring the
        previous handlers. Only from the main thread."""
        previous: dict[int, Any] = {}

        def handler(signum: int, frame: FrameType | None) -> None:
            if self._stop_requested.is_set():
                self.say("stop already in progress; please wait (nodes get SIGKILL if stuck)")
            self._stop_requested.set()

        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, handler)

        def restore() -> None:
            for sig, old in previous.items():
                signal.signal(sig, old)

        return restore

    # ----------------------------------------------------------------- stop
    def stop(self) -> dict[str, int | None]:
        """Stop every node, group by group (SIGINT, then SIGTERM, then SIGKILL, each given
        ``grace`` seconds); returns each node's exit code. Cancels pending restarts and ends
        supervision. Idempotent."""
        self._stopped = True
        self._pending.clear()
        groups = sorted({c.spec.stop_group for c in self.children.values()})
        for group in groups:
            members = [c for c in self.children.values() if c.spec.stop_group == group]
            for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
                alive = [c for c in members if c.proc.poll() is None]
                if not alive:
                    break
                if sig != signal.SIGINT:
                    # Worth saying: a node that ignores SIGINT skips its clean shutdown.
                    names = ", ".join(c.spec.name for c in alive)
                    self.say(f"{names} still running after {self.grace:g} s; sending {sig.name}")
                for c in alive:
                    c.stopping = True
                    with contextlib.suppress(ProcessLookupError):
                        c.proc.send_signal(sig)
                deadline = time.monotonic() + self.grace
                for c in alive:
                    with contextlib.suppress(subprocess.TimeoutExpired):
                        c.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
        codes: dict[str, int | None] = {}
        for name, c in self.children.items():
            c.reader.join(timeout=2.0)
            if c.log is not None and not c.log.closed:
                c.log.close()
            codes[name] = c.proc.returncode
        self.poll()
        return codes

    def __enter__(self) -> ProcessManager:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
