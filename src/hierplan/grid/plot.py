"""Figures of a traverse of unknown terrain, in the style of the paper's Figs. 5 and 6.

Uses matplotlib with the Agg backend (no display needed).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import numpy as np

from hierplan.geometry import ConvexPolygon
from hierplan.grid.explore import ExplorationResult
from hierplan.grid.occupancy import GridFrame, OccupancyGrid

__all__ = ["plot_exploration"]

# Cell classes drawn: 0 unsensed free, 1 unsensed obstacle, 2 sensed free, 3 sensed obstacle.
_COLOURS = ["#dcdcdc", "#9a9a9a", "#ffffff", "#000000"]


def plot_exploration(
    result: ExplorationResult,
    truth: OccupancyGrid,
    out: str | Path,
    *,
    frame: GridFrame | None = None,
    obstacles: Sequence[ConvexPolygon] = (),
    title: str | None = None,
) -> Path:
    """Draw the learned map, the sensed cells, the walked path and the first plan to a PNG.

    With ``frame`` the axes are metres in frame ``map`` (row 0 at the bottom) and ``obstacles``
    are outlined; without it the axes are Moving AI cells (row 0 at the top).
    Returns the path written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch, Rectangle

    known = result.learned.known
    classes = truth.blocked.astype(np.int8) + 2 * known.astype(np.int8)
    h, w = truth.height, truth.width
    fig, ax = plt.subplots(figsize=(7.0, 7.0 * h / w + 0.6), dpi=110)
    if frame is not None:
        dx, dy = frame.cell_size
        extent = (0.0, w * dx, 0.0, h * dy)
        origin: Literal["upper", "lower"] = "lower"

        def xy(cells: Sequence[tuple[int, int]]) -> tuple[list[float], list[float]]:
            pts = [frame.center(c) for c in cells]
            return [p[0] for p in pts], [p[1] for p in pts]

        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        cw, ch = dx, dy
    else:
        extent = (-0.5, w - 0.5, h - 0.5, -0.5)
        origin = "upper"

        def xy(cells: Sequence[tuple[int, int]]) -> tuple[list[float], list[float]]:
            return [float(c[0]) for c in cells], [float(c[1]) for c in cells]

        ax.set_xlabel("column (cells)")
        ax.set_ylabel("row (cells)")
        cw = ch = 1.0
    ax.imshow(
        classes,
        cmap=ListedColormap(_COLOURS),
        vmin=0,
        vmax=3,
        origin=origin,
        extent=extent,
        interpolation="nearest",
    )
    for poly in obstacles:
        v = np.vstack([poly.vertices, poly.vertices[:1]])
        ax.plot(v[:, 0], v[:, 1], color="#b03030", lw=1.0)
    if result.first_plan:
        fx, fy = xy(result.first_plan)
        ax.plot(fx, fy, "--", color="#3060c0", lw=1.2, label="first plan")
    px, py = xy(result.path)
    ax.plot(px, py, "-", color="#d02020", lw=2.0, label="walked path")
    sx, sy = xy(result.path[:1])
    ax.plot(sx, sy, "o", color="#20a020", ms=8, label="start")
    if result.final_plan:
        gx, gy = xy(result.final_plan[-1:])
        ax.plot(gx, gy, "s", color="#f0c000", mec="k", ms=9, label="goal")
    # Sensor window at the last position.
    k = result.sensor_horizon
    lx, ly = xy(result.path[-1:])
    ax.add_patch(
        Rectangle(
            (lx[0] - (k + 0.5) * cw, ly[0] - (k + 0.5) * ch),
            (2 * k + 1) * cw,
            (2 * k + 1) * ch,
            fill=False,
            ec="#20a020",
            lw=1.0,
            ls=":",
        )
    )
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    handles, _ = ax.get_legend_handles_labels()
    handles += [
        Patch(fc=_COLOURS[2], ec="k", lw=0.5, label="sensed free"),
        Patch(fc=_COLOURS[3], label="sensed obstacle"),
        Patch(fc=_COLOURS[0], ec="k", lw=0.5, label="unknown free"),
        Patch(fc=_COLOURS[1], label="unknown obstacle"),
    ]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=4, fontsize=8)
    ax.set_title(
        title
        or (
            f"{result.algorithm}, {result.connectivity}-connected, horizon {k}: {result.status}, "
            f"{result.replans} replans, {result.expansions} expansions"
        ),
        fontsize=10,
    )
    fig.tight_layout()
    p = Path(out)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p)
    plt.close(fig)
    return p
