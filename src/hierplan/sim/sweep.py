"""Run the whole-stack simulator over many worlds, in parallel processes, and summarise.

Each world runs in a process of its own (at most ``jobs`` at once), so a simulation that
crashes the interpreter, raises, or hangs past the wall-clock guard costs one row, never the
sweep: an exception becomes an ``"error"`` row, a run past the guard is killed and becomes a
``"timeout"`` row. The simulator is injected (:class:`Simulator`); :func:`lockstep_simulator`
gives the real one, :func:`hierplan.sim.lockstep.simulate_world` with its ``SimConfig``.
"""

from __future__ import annotations

import contextlib
import importlib
import json
import math
import multiprocessing
import multiprocessing.connection
import os
import statistics
import tempfile
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from hierplan.errors import HierplanError
from hierplan.sim.worlds import DEFAULT_OBSTACLE_COUNTS, dump_world, random_world
from hierplan.world import World, WorldError, load_world

__all__ = [
    "DEFAULT_GUARD_S",
    "ROW_KEYS",
    "SimResult",
    "SimulateFn",
    "Simulator",
    "SimulatorUnavailableError",
    "SkippedWorld",
    "SweepError",
    "SweepOptions",
    "SweepResult",
    "WorldJob",
    "dir_jobs",
    "format_progress",
    "format_summary",
    "lockstep_simulator",
    "random_jobs",
    "repro_command",
    "run_sweep",
    "summarise",
    "write_json",
]

#: Default wall-clock guard (s) per world: far beyond any sane run, so it only ends hung ones.
DEFAULT_GUARD_S = 1800.0

#: Keys of every row, in table order.
ROW_KEYS = (
    "index",
    "world",
    "source",
    "seed",
    "obstacles",
    "outcome",
    "reached_goal",
    "collision",
    "min_clearance",
    "time_to_goal",
    "wheel_violations",
    "filter_interventions",
    "reason",
    "wall_time",
    "command",
)


class SweepError(HierplanError):
    """The sweep cannot start: no worlds, an unreadable directory, a bad option."""


class SimulatorUnavailableError(SweepError):
    """The lockstep simulator (:mod:`hierplan.sim.lockstep`) cannot be imported."""


class SimResult(Protocol):
    """What the sweep reads of a simulator run (``hierplan.sim.lockstep.SimRun``)."""

    @property
    def outcome(self) -> str: ...
    @property
    def reason(self) -> str: ...
    @property
    def reached_goal(self) -> bool: ...
    @property
    def collision(self) -> bool: ...
    @property
    def min_clearance(self) -> float: ...
    @property
    def time_to_goal(self) -> float | None: ...
    @property
    def wheel_violations(self) -> int: ...
    @property
    def filter_interventions(self) -> int: ...
    @property
    def wall_time(self) -> float: ...
    def to_record(self) -> dict[str, Any]: ...


#: ``simulate_world(world, config) -> SimRun``.
SimulateFn = Callable[[World, Any], SimResult]


@dataclass(frozen=True)
class Simulator:
    """The simulate function and the config type it takes, which is built as
    ``config(unknown=..., seed=..., camera=..., t_max=...)``; ``warm_up(world, config)``, if
    given, prepares this process for such runs (forked workers inherit what it built)."""

    simulate: SimulateFn
    config: Callable[..., Any]
    warm_up: Callable[[Any, Any], None] | None = None


def lockstep_simulator() -> Simulator:
    """The real simulator, imported now (it is heavy, and may be absent in a partial checkout).

    Raises:
        SimulatorUnavailableError: :mod:`hierplan.sim.lockstep` cannot be imported or lacks
            ``simulate_world``/``SimConfig``.
    """
    try:
        lockstep = importlib.import_module("hierplan.sim.lockstep")
        return Simulator(
            simulate=lockstep.simulate_world, config=lockstep.SimConfig, warm_up=lockstep.warm_up
        )
    except (ImportError, AttributeError) as exc:
        raise SimulatorUnavailableError(
            f"the lockstep simulator hierplan.sim.lockstep is not available ({exc})"
        ) from exc


@dataclass(frozen=True)
class SweepOptions:
    """Per-run settings: ``unknown`` map, simulated ``camera``, simulated-time limit ``t_max``
    (s; ``None``: the simulator's default), wall-clock ``guard_s`` (s) per world, ``jobs``
    worker processes, ``save_worlds``: a directory every world is written to before it runs."""

    unknown: bool = False
    camera: bool = False
    t_max: float | None = None
    guard_s: float = DEFAULT_GUARD_S
    jobs: int = 1
    save_worlds: Path | None = None


@dataclass(frozen=True)
class WorldJob:
    """One world to run: a random one (``n_obstacles``, ``seed``) drawn in the worker, or a
    loaded ``world`` from the file ``source``; ``seed`` also seeds the simulator's noise."""

    index: int
    seed: int
    n_obstacles: int
    world: World | None = None
    source: Path | None = None

    @property
    def name(self) -> str:
        """The world's name (random worlds: ``random-N-sS``)."""
        return (
            self.world.name if self.world is not None else f"random-{self.n_obstacles}-s{self.seed}"
        )


@dataclass(frozen=True)
class SkippedWorld:
    """A world file that could not be loaded: its path and why."""

    path: Path
    reason: str


@dataclass
class SweepResult:
    """Every row (in world order), the skipped files, and the summary of :func:`summarise`."""

    rows: list[dict[str, Any]]
    skipped: list[SkippedWorld] = field(default_factory=list)

    @property
    def all_reached(self) -> bool:
        """Every world ran and reached the goal, and no file was skipped."""
        return not self.skipped and all(r["reached_goal"] for r in self.rows)

    def to_json(self) -> dict[str, Any]:
        """Rows, skipped files and the summary as JSON-able data."""
        return {
            "rows": self.rows,
            "skipped": [{"path": str(s.path), "reason": s.reason} for s in self.skipped],
            "summary": summarise(self.rows, self.skipped),
        }


def random_jobs(
    count: int, obstacles: Sequence[int] = DEFAULT_OBSTACLE_COUNTS, seed: int = 0
) -> list[WorldJob]:
    """``count`` random-world jobs: job ``i`` has ``obstacles[i % len]`` obstacles, seed ``seed + i``.

    Raises:
        SweepError: ``count`` < 1, ``obstacles`` empty or holding a negative count.
    """
    if count < 1:
        raise SweepError(f"--random: need at least one world, got {count}")
    if not obstacles or any(n < 0 for n in obstacles):
        raise SweepError(f"--obstacles: need non-negative counts, got {list(obstacles)}")
    return [
        WorldJob(index=i, seed=seed + i, n_obstacles=obstacles[i % len(obstacles)])
        for i in range(count)
    ]


def dir_jobs(directory: Path, seed: int = 0) -> tuple[list[WorldJob], list[SkippedWorld]]:
    """Jobs for every ``*.yaml``/``*.yml`` world file in ``directory`` (sorted by name), file
    ``i`` with simulator seed ``seed + i``; files :func:`load_world` refuses are skipped.

    Raises:
        SweepError: ``directory`` is not a directory or holds no world file.
    """
    if not directory.is_dir():
        raise SweepError(f"{directory}: not a directory")
    paths = sorted(p for p in directory.iterdir() if p.suffix in (".yaml", ".yml") and p.is_file())
    if not paths:
        raise SweepError(f"{directory}: no world files (*.yaml, *.yml)")
    jobs: list[WorldJob] = []
    skipped: list[SkippedWorld] = []
    for p in paths:
        try:
            world = load_world(p)
        except WorldError as exc:
            skipped.append(SkippedWorld(p, str(exc)))
            continue
        i = len(jobs)
        jobs.append(WorldJob(i, seed + i, len(world.obstacles), world=world, source=p))
    return jobs, skipped


def repro_command(job: WorldJob, options: SweepOptions) -> str:
    """The command line that re-runs one world alone."""
    flags = (" --unknown" if options.unknown else "") + (" --camera" if options.camera else "")
    if job.source is not None:
        return f"./hierplan simulate {job.source} --seed {job.seed}{flags}"
    return f"./hierplan simulate --random {job.n_obstacles} --seed {job.seed}{flags}"


def _finite(x: Any) -> float | None:
    if x is None:
        return None
    v = float(x)
    return v if math.isfinite(v) else None


def _jsonable(x: Any) -> Any:
    """``x`` as plain JSON data: numpy values unwrapped, non-finite floats as ``None``."""
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if hasattr(x, "tolist"):  # numpy scalars and arrays
        return _jsonable(x.tolist())
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if x is None or isinstance(x, bool | int | str):
        return x
    return str(x)


def _row(job: WorldJob, options: SweepOptions, **values: Any) -> dict[str, Any]:
    row: dict[str, Any] = {
        "index": job.index,
        "world": job.name,
        "source": str(job.source) if job.source is not None else None,
        "seed": job.seed,
        "obstacles": job.n_obstacles,
        "outcome": "error",
        "reached_goal": False,
        "collision": False,
        "min_clearance": None,
        "time_to_goal": None,
        "wheel_violations": 0,
        "filter_interventions": 0,
        "reason": "",
        "wall_time": 0.0,
        "command": repro_command(job, options),
    }
    row.update(values)
    return row


def _run_one(job: WorldJob, options: SweepOptions, sim: Simulator) -> dict[str, Any]:
    """Run one world in this process; every exception becomes an ``"error"`` row."""
    t0 = time.monotonic()
    try:
        world = job.world if job.world is not None else random_world(job.n_obstacles, job.seed)
        if options.save_worlds is not None:
            dump_world(world, options.save_worlds / f"{world.name}.yaml")
    except Exception as exc:  # any failure of one world is that world's row
        last = traceback.format_exception_only(exc)[-1].strip()
        return _row(job, options, reason=f"world not prepared: {last}")
    try:
        config = sim.config(
            unknown=options.unknown, seed=job.seed, camera=options.camera, t_max=options.t_max
        )
        run = sim.simulate(world, config)
        row = _row(
            job,
            options,
            outcome=str(run.outcome),
            reached_goal=bool(run.reached_goal),
            collision=bool(run.collision),
            min_clearance=_finite(run.min_clearance),
            time_to_goal=_finite(run.time_to_goal),
            wheel_violations=int(run.wheel_violations),
            filter_interventions=int(run.filter_interventions),
            reason=str(run.reason),
            wall_time=round(time.monotonic() - t0, 3),
        )
        if not row["reached_goal"]:
            row["record"] = _jsonable(run.to_record())
        return row
    except Exception as exc:  # any failure of one world is that world's row
        last = traceback.format_exception_only(exc)[-1].strip()
        return _row(
            job,
            options,
            outcome="error",
            reason=f"simulator raised {last}",
            wall_time=round(time.monotonic() - t0, 3),
        )


def _warm(job: WorldJob, options: SweepOptions, sim: Simulator) -> None:
    """Let the simulator prepare the parent for runs like ``job`` (the solvers: ~1-2 s a world
    otherwise); a failure here is left to that world's own run to report."""
    assert sim.warm_up is not None
    with contextlib.suppress(Exception):  # the world's own run names any fault
        world = job.world if job.world is not None else random_world(job.n_obstacles, job.seed)
        config = sim.config(
            unknown=options.unknown, seed=job.seed, camera=options.camera, t_max=options.t_max
        )
        sim.warm_up(world, config)


def _worker(
    conn: multiprocessing.connection.Connection,
    job: WorldJob,
    options: SweepOptions,
    sim: Simulator,
) -> None:
    try:
        row = _run_one(job, options, sim)
        try:
            conn.send(row)
        except Exception as exc:  # e.g. an unpicklable record
            row.pop("record", None)
            row["reason"] = (row["reason"] + f"; record not sent: {exc}").lstrip("; ")
            conn.send(row)
    finally:
        conn.close()


def _context() -> multiprocessing.context.ForkContext | multiprocessing.context.SpawnContext:
    # fork: the worker inherits the parent's imports and the injected simulator, so neither
    # needs to be importable by name or picklable; spawn elsewhere.
    if "fork" in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("fork")
    return multiprocessing.get_context("spawn")


@dataclass
class _Running:
    job: WorldJob
    process: multiprocessing.process.BaseProcess
    conn: multiprocessing.connection.Connection
    started: float


def _iter_rows(
    jobs: Sequence[WorldJob], options: SweepOptions, sim: Simulator
) -> Iterator[dict[str, Any]]:
    """Rows in the order the worlds finish, at most ``options.jobs`` processes at once."""
    ctx = _context()
    if sim.warm_up is not None and jobs and ctx.get_start_method() == "fork":
        _warm(jobs[0], options, sim)
    pending = list(reversed(jobs))
    running: dict[multiprocessing.connection.Connection, _Running] = {}
    try:
        while pending or running:
            while pending and len(running) < options.jobs:
                job = pending.pop()
                recv, send = ctx.Pipe(duplex=False)
                proc = ctx.Process(
                    target=_worker, args=(send, job, options, sim), name=f"sweep-{job.name}"
                )
                proc.start()
                send.close()  # the parent's copy; EOF on recv then means the worker is gone
                running[recv] = _Running(job, proc, recv, time.monotonic())
            now = time.monotonic()
            wait_s = max(0.0, min(r.started + options.guard_s for r in running.values()) - now)
            ready = multiprocessing.connection.wait(list(running), timeout=wait_s)
            for conn in ready:
                assert isinstance(conn, multiprocessing.connection.Connection)
                r = running.pop(conn)
                try:
                    row: dict[str, Any] = conn.recv()
                except EOFError:
                    r.process.join()
                    row = _row(
                        r.job,
                        options,
                        outcome="error",
                        reason=f"worker process died (exit code {r.process.exitcode})",
                        wall_time=round(time.monotonic() - r.started, 3),
                    )
                conn.close()
                r.process.join()
                yield row
            now = time.monotonic()
            for conn, r in list(running.items()):
                if now - r.started >= options.guard_s:
                    del running[conn]
                    r.process.kill()
                    r.process.join()
                    conn.close()
                    yield _row(
                        r.job,
                        options,
                        outcome="timeout",
                        reason=(
                            f"no result within the wall-clock guard of {options.guard_s:g} s; "
                            "the run was killed"
                        ),
                        wall_time=round(now - r.started, 3),
                    )
    finally:
        for r in running.values():
            r.process.kill()
            r.process.join()
            r.conn.close()


def run_sweep(
    jobs: Sequence[WorldJob],
    sim: Simulator,
    options: SweepOptions = SweepOptions(),
    skipped: Iterable[SkippedWorld] = (),
    progress: Callable[[int, int, dict[str, Any]], None] | None = None,
) -> SweepResult:
    """Run every job in its own process and collect one row per world (see :data:`ROW_KEYS`;
    a failed run's row also carries the simulator's ``record``), sorted by world index.

    ``progress(done, total, row)`` is called as each world finishes. Distances in m, times in
    s (``time_to_goal`` simulated, ``wall_time`` wall clock).

    Raises:
        SweepError: ``options.jobs`` < 1 or ``options.guard_s`` not positive.
    """
    if options.jobs < 1:
        raise SweepError(f"--jobs: need at least 1 process, got {options.jobs}")
    if not options.guard_s > 0:
        raise SweepError(f"guard: need a positive number of seconds, got {options.guard_s}")
    rows: list[dict[str, Any]] = []
    for row in _iter_rows(jobs, options, sim):
        rows.append(row)
        if progress is not None:
            progress(len(rows), len(jobs), row)
    rows.sort(key=lambda r: int(r["index"]))
    return SweepResult(rows=rows, skipped=list(skipped))


def format_progress(done: int, total: int, row: dict[str, Any]) -> str:
    """One progress line, e.g. ``[ 17/200] random-12-s1017 goal 41.2 s clearance 0.031 m``."""
    width = len(str(total))
    parts = [f"[{done:>{width}}/{total}] {row['world']} {row['outcome']}"]
    if row["time_to_goal"] is not None:
        parts.append(f"{row['time_to_goal']:.1f} s")
    if row["min_clearance"] is not None:
        parts.append(f"clearance {row['min_clearance']:.3f} m")
    line = " ".join(parts)
    if not row["reached_goal"] and row["reason"]:
        line += f": {row['reason']}"
    return line


def _stats(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    reached = [r for r in rows if r["reached_goal"]]
    clear = [r["min_clearance"] for r in rows if r["min_clearance"] is not None]
    times = [r["time_to_goal"] for r in reached if r["time_to_goal"] is not None]
    return {
        "runs": len(rows),
        "reached": len(reached),
        "success_pct": round(100.0 * len(reached) / len(rows), 1) if rows else None,
        "collisions": sum(1 for r in rows if r["collision"]),
        "min_clearance": min(clear) if clear else None,
        "median_time_to_goal": statistics.median(times) if times else None,
    }


def _filter_stats(rows: Sequence[dict[str, Any]]) -> dict[str, int]:
    """The safety filter over ``rows``: commands it changed, the runs in which it changed any,
    and of them the runs that reached the goal (target: none)."""
    fired = [r for r in rows if r.get("filter_interventions", 0)]
    return {
        "interventions": sum(int(r.get("filter_interventions", 0)) for r in rows),
        "runs_fired": len(fired),
        "fired_at_goal": sum(1 for r in fired if r["reached_goal"]),
    }


def summarise(
    rows: Sequence[dict[str, Any]], skipped: Sequence[SkippedWorld] = ()
) -> dict[str, Any]:
    """Per obstacle count and in total: runs, reached, success %, collisions, the smallest
    clearance (m), the median simulated time to goal (s); the failed rows (world, outcome,
    reason, command) and the number of skipped files."""
    by_count: dict[int, list[dict[str, Any]]] = {}
    for r in rows:
        by_count.setdefault(int(r["obstacles"]), []).append(r)
    return {
        "by_obstacles": {str(n): _stats(by_count[n]) for n in sorted(by_count)},
        "total": _stats(rows),
        "failures": [
            {k: r[k] for k in ("world", "seed", "outcome", "reason", "command")}
            for r in rows
            if not r["reached_goal"]
        ],
        "skipped": len(skipped),
        "filter": _filter_stats(rows),
    }


def _cell(v: Any, fmt: str) -> str:
    if v is None:
        return "-"
    if fmt.endswith("%"):
        return format(v, fmt[:-1]) + "%"
    return format(v, fmt)


def format_summary(result: SweepResult) -> str:
    """The summary table, the failures with their reasons and re-run commands, skipped files."""
    s = summarise(result.rows, result.skipped)
    head = f"{'obstacles':>9} {'runs':>5} {'reached':>7} {'success':>8} {'collisions':>10} "
    head += f"{'min clear m':>11} {'median t s':>10}"
    lines = [head]

    def line(label: str, st: dict[str, Any]) -> str:
        return (
            f"{label:>9} {st['runs']:>5} {st['reached']:>7} "
            f"{_cell(st['success_pct'], '.1f%'):>8} "
            f"{st['collisions']:>10} {_cell(st['min_clearance'], '.3f'):>11} "
            f"{_cell(st['median_time_to_goal'], '.1f'):>10}"
        )

    for n, st in s["by_obstacles"].items():
        lines.append(line(n, st))
    lines.append(line("total", s["total"]))
    f = s["filter"]
    lines.append(
        f"safety filter: {f['interventions']} commands changed in {f['runs_fired']} runs, "
        f"{f['fired_at_goal']} of them at the goal"
    )
    if s["failures"]:
        lines.append(f"\n{len(s['failures'])} failed:")
        for f in s["failures"]:
            lines.append(f"  {f['world']} {f['outcome']}: {f['reason'] or '(no reason given)'}")
            lines.append(f"    {f['command']}")
    if result.skipped:
        lines.append(f"\n{len(result.skipped)} world file(s) skipped:")
        for sk in result.skipped:
            lines.append(f"  {sk.path}: {sk.reason}")
    return "\n".join(lines)


def write_json(result: SweepResult, path: Path) -> None:
    """Write :meth:`SweepResult.to_json` to ``path`` atomically (a temporary file in the same
    directory, then a rename): a reader sees the old file or the whole new one.

    Raises:
        OSError: the file cannot be written.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(result.to_json(), f, indent=1, allow_nan=False)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)  # mkstemp creates 0600; an output file is for everyone
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
