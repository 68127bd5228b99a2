"""The exact shortest path in a polygonal free region, by visibility graph (test oracle).

The shortest path between two points of a closed polygonal region bends only at region
vertices, so Dijkstra over the graph of mutually visible vertices (plus start and goal) finds
it. Quadratic in the vertex count: fine for the small worlds of the tests and the benchmark.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
import shapely
from numpy.typing import NDArray

__all__ = ["visibility_shortest_path"]


def _vertices(free: shapely.Geometry) -> NDArray[np.float64]:
    rings = []
    for poly in shapely.get_parts(free):
        rings.append(np.asarray(poly.exterior.coords)[:-1])
        rings.extend(np.asarray(r.coords)[:-1] for r in poly.interiors)
    return np.unique(np.vstack(rings), axis=0) if rings else np.zeros((0, 2))


def visibility_shortest_path(
    free: shapely.Geometry, start: tuple[float, float], goal: tuple[float, float]
) -> float:
    """Length (m) of the shortest path from ``start`` to ``goal`` inside ``free`` (inf if none)."""
    region = shapely.buffer(free, 1e-9)  # closed region, with slack for round-off
    shapely.prepare(region)
    pts = np.vstack([np.asarray([start, goal], dtype=np.float64), _vertices(free)])
    n = pts.shape[0]
    i, j = np.triu_indices(n, k=1)
    segs = shapely.linestrings(np.stack([pts[i], pts[j]], axis=1))
    visible = shapely.covers(region, segs)
    adj: list[list[tuple[int, float]]] = [[] for _ in range(n)]
    for a, b in zip(i[visible].tolist(), j[visible].tolist(), strict=True):
        d = math.hypot(*(pts[a] - pts[b]))
        adj[a].append((b, d))
        adj[b].append((a, d))
    dist = [math.inf] * n
    dist[0] = 0.0
    heap = [(0.0, 0)]
    while heap:
        d, u = heapq.heappop(heap)
        if u == 1:
            return d
        if d > dist[u]:
            continue
        for v, w in adj[u]:
            if d + w < dist[v]:
                dist[v] = d + w
                heapq.heappush(heap, (d + w, v))
    return math.inf
