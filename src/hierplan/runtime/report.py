"""What a closed-loop run did, computed from its bag: ``summary.json`` numbers and the figures.

:func:`load_run` decodes the topics of the contract from a rosbag2 recording (with rosbags, no
rclpy); :func:`summarise` turns them into the summary (time to goal, path length driven,
minimum clearance of the robot disc from the obstacles along the ground truth (moving obstacles
where they were at each pose's world time, its stamp less the emulator's ``world_epoch``), wheel speeds
against the limits, solve-time percentiles, plans); :func:`plot_map` and :func:`plot_wheels`
draw the paper's Fig. 14/15-style map and the wheel speeds against time (matplotlib, Agg).

Times in the summary are the messages' header stamps (simulated time when the graph runs with
a time scale), in seconds; lengths in metres; speeds in m/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hierplan.bag.io import open_bag
from hierplan.runtime.errors import HierplanRuntimeError
from hierplan.world import World

__all__ = [
    "STATUS_NAMES",
    "Plan",
    "ReportError",
    "RunData",
    "load_run",
    "plot_map",
    "plot_wheels",
    "summarise",
]

#: PlannerStatus codes (hierplan_msgs/PlannerStatus.msg) by value.
STATUS_NAMES = {
    0: "OK",
    1: "UNREACHABLE",
    2: "INVALID_INPUT",
    3: "NO_POSE",
    4: "SOLVER_FAILED",
    5: "STALE_INPUT",
    6: "NO_PLAN",
    7: "GOAL_REACHED",
    8: "COLLISION",
    9: "CONNECTION_LOST",
    10: "NO_GOAL",
}
GOAL_REACHED = 7
COLLISION = 8


class ReportError(HierplanRuntimeError):
    """The bag lacks what the summary needs (e.g. no ground truth at all)."""


@dataclass
class Plan:
    """One global plan: feasible sets (vertex arrays, m) and waypoints (m)."""

    plan_id: int
    stamp: float
    sets: list[np.ndarray]
    waypoints: np.ndarray


@dataclass
class RunData:
    """The decoded topics of one run (times in s from header stamps)."""

    ground_truth: np.ndarray  # (n, 3): t, x, y
    wheels: np.ndarray  # (n, 3): t, left, right (commands on wheel_speeds)
    applied: np.ndarray  # (n, 3): t, left, right (the emulator's motors), may be empty
    solve_times: list[float] = field(default_factory=list)
    trajectories: list[tuple[float, int, np.ndarray, np.ndarray]] = field(default_factory=list)
    plans: dict[int, Plan] = field(default_factory=dict)
    statuses: list[tuple[float, str, int, str]] = field(default_factory=list)
    #: The stamp of world time 0 (s; the emulator's ``world_epoch``), None when not recorded.
    world_epoch: float | None = None


def _stamp(header: Any) -> float:
    return float(header.stamp.sec) + 1e-9 * float(header.stamp.nanosec)


def _rows(rows: list[tuple[float, ...]], width: int) -> np.ndarray:
    return np.array(rows, dtype=np.float64).reshape(-1, width)


def load_run(bag_path: str | Path, namespace: str = "") -> RunData:
    """Decode the run recorded in ``bag_path`` (topics under ``namespace``, default root).

    Raises :class:`hierplan.bag.BagError` for a missing or corrupt bag.
    """
    ns = "/" + namespace.strip("/") + "/" if namespace.strip("/") else "/"
    gt: list[tuple[float, ...]] = []
    wheels: list[tuple[float, ...]] = []
    applied: list[tuple[float, ...]] = []
    run = RunData(_rows([], 3), _rows([], 3), _rows([], 3))
    topics = {
        ns + t
        for t in (
            "ground_truth_pose",
            "wheel_speeds",
            "applied_wheel_speeds",
            "trajectory",
            "feasible_sets",
            "planner_status",
            "world_epoch",
        )
    }
    with open_bag(bag_path) as bag:
        for raw in bag.messages(topics):
            name = raw.topic[len(ns) :]
            m = bag.decode(raw)
            if name == "ground_truth_pose":
                gt.append((_stamp(m.header), m.pose.position.x, m.pose.position.y))
            elif name == "wheel_speeds":
                wheels.append((_stamp(m.header), m.left, m.right))
            elif name == "applied_wheel_speeds":
                applied.append((_stamp(m.header), m.left, m.right))
            elif name == "trajectory":
                run.solve_times.append(float(m.solve_time))
                ctrl = np.array([[p.x, p.y] for p in m.control_points], dtype=np.float64)
                run.trajectories.append(
                    (_stamp(m.header), int(m.degree), np.asarray(m.knots, dtype=np.float64), ctrl)
                )
            elif name == "feasible_sets":
                if int(m.plan_id) not in run.plans:
                    sets = [
                        np.array([[v.x, v.y] for v in s.vertices], dtype=np.float64) for s in m.sets
                    ]
                    wps = np.array([[p.x, p.y] for p in m.waypoints], dtype=np.float64)
                    run.plans[int(m.plan_id)] = Plan(
                        int(m.plan_id), _stamp(m.header), sets, wps.reshape(-1, 2)
                    )
            elif name == "planner_status":
                run.statuses.append((_stamp(m.header), str(m.node), int(m.code), str(m.message)))
            elif name == "world_epoch":
                run.world_epoch = float(m.sec) + 1e-9 * float(m.nanosec)
    run.ground_truth = _rows(gt, 3)
    run.wheels = _rows(wheels, 3)
    run.applied = _rows(applied, 3)
    return run


def _percentile(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


def clearance(world: World, xy: np.ndarray, times: np.ndarray | None = None) -> np.ndarray:
    """Per point (n x 2, m): distance of the robot disc centred there from the nearest
    obstacle, i.e. distance to the obstacle minus the robot radius (m; negative = overlap).
    With ``times`` (n, s of world time) each point is measured against the obstacles where
    they are at its time (:meth:`World.at`); without, against the obstacles as written."""
    pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    if times is not None and world.motions:
        ts = np.asarray(times, dtype=np.float64).reshape(-1)
        return np.array([clearance(world.at(float(t)), p)[0] for t, p in zip(ts, pts, strict=True)])
    best = np.full(len(pts), math.inf)
    for poly in world.obstacles:
        best = np.minimum(best, -poly.margins(pts))
    return np.asarray(best - world.robot.radius, dtype=np.float64)


def summarise(run: RunData, world: World, goal_tolerance: float | None = None) -> dict[str, Any]:
    """The summary of a run as plain JSON-able data.

    ``time_to_goal`` runs from the first non-zero wheel command to the first GOAL_REACHED
    status (from the rhc_planner when it reported one, else any node); ``None`` when the goal
    was not reached. ``goal_tolerance`` (m, default the robot radius) only feeds
    ``final_distance_ok``. Raises :class:`ReportError` when there is no ground truth.
    """
    if len(run.ground_truth) == 0:
        raise ReportError("the recording has no ground_truth_pose: did qwerk_emulator run?")
    r = world.robot
    gt = run.ground_truth
    xy = gt[:, 1:3]
    steps = np.diff(xy, axis=0)
    length = float(np.hypot(steps[:, 0], steps[:, 1]).sum()) if len(xy) > 1 else 0.0
    epoch = run.world_epoch
    clear = clearance(world, xy, None if epoch is None else gt[:, 0] - epoch)
    i_min = int(np.argmin(clear)) if len(clear) else 0
    goal = np.asarray(world.goal, dtype=np.float64)
    final_dist = float(np.hypot(*(xy[-1] - goal)))

    reached = [s for s in run.statuses if s[2] == GOAL_REACHED]
    from_rhc = [s for s in reached if s[1].endswith("rhc_planner")]
    goal_status = (from_rhc or reached)[0] if (from_rhc or reached) else None
    moving = (
        run.wheels[np.abs(run.wheels[:, 1:]).max(axis=1) > 1e-9]
        if len(run.wheels)
        else np.zeros((0, 3))
    )
    t_start = float(moving[0, 0]) if len(moving) else float(gt[0, 0])
    time_to_goal = None if goal_status is None else float(goal_status[0] - t_start)
    collisions = [s for s in run.statuses if s[2] == COLLISION]

    w = run.wheels[:, 1:] if len(run.wheels) else np.zeros((0, 2))
    max_cmd = float(np.abs(w).max()) if len(w) else 0.0
    out_of_bounds = int(
        np.count_nonzero(
            (w > r.max_wheel_speed + 1e-9).any(axis=1) | (w < r.min_wheel_speed - 1e-9).any(axis=1)
        )
    )
    applied = run.applied[:, 1:] if len(run.applied) else np.zeros((0, 2))
    tol = goal_tolerance if goal_tolerance is not None else r.radius
    last_status: dict[str, str] = {}
    for _, node, code, msg in run.statuses:
        last_status[node] = f"{STATUS_NAMES.get(code, str(code))}: {msg}"
    return {
        "world": world.name,
        "goal_reached": goal_status is not None,
        "goal_reached_by": None if goal_status is None else goal_status[1],
        "time_to_goal_s": time_to_goal,
        "sim_duration_s": float(gt[-1, 0] - gt[0, 0]),
        "path_length_m": length,
        "straight_line_m": float(np.hypot(*(goal - np.asarray(world.start[:2])))),
        "final_distance_to_goal_m": final_dist,
        "final_distance_ok": final_dist <= tol,
        "min_clearance_m": float(clear[i_min]) if len(clear) else None,
        "min_clearance_at": [float(xy[i_min, 0]), float(xy[i_min, 1])],
        "robot_radius_m": r.radius,
        "collision_reported": bool(collisions),
        "max_wheel_speed_cmd_mps": max_cmd,
        "max_wheel_speed_applied_mps": float(np.abs(applied).max()) if len(applied) else None,
        "wheel_speed_limits_mps": [r.min_wheel_speed, r.max_wheel_speed],
        "wheel_commands": len(w),
        "wheel_commands_out_of_bounds": out_of_bounds,
        "trajectories": len(run.solve_times),
        "solve_time_p50_s": _percentile(run.solve_times, 50),
        "solve_time_p99_s": _percentile(run.solve_times, 99),
        "solve_time_max_s": max(run.solve_times) if run.solve_times else None,
        "plans": len(run.plans),
        "replans": max(0, len(run.plans) - 1),
        "ground_truth_poses": len(gt),
        "last_status": last_status,
    }


def _sample_bspline(degree: int, knots: np.ndarray, ctrl: np.ndarray) -> np.ndarray | None:
    from scipy.interpolate import BSpline

    if len(ctrl) < degree + 1 or len(knots) != len(ctrl) + degree + 1:
        return None
    t0, t1 = knots[degree], knots[-degree - 1]
    if not t1 > t0:
        return None
    ts = np.linspace(t0, t1, 40)
    return np.asarray(BSpline(knots, ctrl, degree)(ts), dtype=np.float64)


def plot_map(run: RunData, world: World, path: Path, title: str = "") -> None:
    """The field, obstacles, every plan's feasible sets (the last one darker), the planned
    waypoints, sampled B-spline trajectories and the driven ground truth, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Polygon, Rectangle

    fig, ax = plt.subplots(figsize=(9, 9 * world.height / world.width + 0.8))
    ax.add_patch(Rectangle((0, 0), world.width, world.height, fill=False, lw=1.5, color="k"))
    plans = sorted(run.plans.values(), key=lambda p: p.stamp)
    for k, plan in enumerate(plans):
        last = k == len(plans) - 1
        for s in plan.sets:
            if len(s) >= 3:
                ax.add_patch(
                    Polygon(
                        s,
                        closed=True,
                        facecolor="tab:green",
                        alpha=0.18 if last else 0.04,
                        edgecolor="tab:green",
                        lw=0.8 if last else 0.3,
                    )
                )
        if last and len(plan.waypoints):
            ax.plot(*plan.waypoints.T, "--", color="tab:green", lw=1.5, label="global path")
    for poly in world.outlines:
        ax.add_patch(Polygon(poly.vertices, closed=True, color="0.35"))
    step = max(1, len(run.trajectories) // 40)
    labelled = False
    for _, degree, knots, ctrl in run.trajectories[::step]:
        pts = _sample_bspline(degree, knots, ctrl)
        if pts is not None:
            ax.plot(
                *pts.T,
                color="tab:blue",
                lw=0.6,
                alpha=0.6,
                label=None if labelled else "planned trajectories",
            )
            labelled = True
    gt = run.ground_truth
    if len(gt):
        ax.plot(gt[:, 1], gt[:, 2], color="tab:red", lw=2, label="driven (ground truth)")
        ax.add_patch(
            Circle(
                (float(gt[-1, 1]), float(gt[-1, 2])),
                world.robot.radius,
                fill=False,
                color="tab:red",
            )
        )
    ax.plot(*world.start[:2], "o", color="k", label="start")
    ax.plot(*world.goal, "*", color="gold", ms=14, mec="k", label="goal")
    ax.set_xlim(-0.05, world.width + 0.05)
    ax.set_ylim(-0.05, world.height + 0.05)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or f"{world.name}: feasible sets, planned and driven paths")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_wheels(run: RunData, world: World, path: Path) -> None:
    """Commanded (and applied, if recorded) wheel rim speeds against time, with the limits."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4))
    t0 = float(run.ground_truth[0, 0]) if len(run.ground_truth) else 0.0
    if len(run.wheels):
        t = run.wheels[:, 0] - t0
        ax.step(t, run.wheels[:, 1], where="post", lw=1.2, label="left command")
        ax.step(t, run.wheels[:, 2], where="post", lw=1.2, label="right command")
    if len(run.applied):
        t = run.applied[:, 0] - t0
        ax.plot(t, run.applied[:, 1], lw=0.7, alpha=0.6, label="left applied")
        ax.plot(t, run.applied[:, 2], lw=0.7, alpha=0.6, label="right applied")
    r = world.robot
    ax.axhline(r.max_wheel_speed, color="k", ls="--", lw=1, label="limits")
    ax.axhline(r.min_wheel_speed, color="k", ls="--", lw=1)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("wheel rim speed (m/s)")
    ax.set_title(f"{world.name}: wheel speeds")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
