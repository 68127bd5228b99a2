"""Grid planners: A* against networkx, and incremental replanning against A* from scratch.

Run: ``.venv/bin/python -m bench.bench_grid [--quick]``. Prints Markdown tables and writes
``out/bench/grid.json``. Needs the Moving AI files in ``<repo>/../shared/movingai``.

1. A* on the 512 x 512 Moving AI maps against ``networkx.astar_path`` on the same 8-connected
   grid graph (same weights, same octile heuristic), same scenario rows, same run. networkx's
   expansions are counted by wrapping its adjacency map (``astar_path`` reads ``G._adj[u]``
   once per expanded node) in a separate run, so its timed run is unmodified.
2. Traverses of unknown terrain with a sensor horizon of 10 cells: total expansions and
   planning time of D* Lite and LPA* against A* from scratch at every replan.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time
from pathlib import Path
from typing import Any

import networkx as nx
import numpy as np

from hierplan.grid import GridGraph, OccupancyGrid, astar, explore, read_map, read_scenarios

REPO = Path(__file__).resolve().parent.parent
MOVINGAI = REPO.parent / "shared" / "movingai"
OUT = REPO / "out" / "bench" / "grid.json"
SQRT2 = math.sqrt(2.0)


class _CountingAdj(dict[Any, Any]):
    """An adjacency map that counts lookups (networkx's A* does one per expansion)."""

    lookups = 0

    def __getitem__(self, key: Any) -> Any:
        _CountingAdj.lookups += 1
        return dict.__getitem__(self, key)


def nx_grid(grid: OccupancyGrid) -> nx.Graph:
    """The 8-connected, no-corner-cutting grid as a networkx graph with "weight" attributes."""
    b = grid.blocked
    h, w = b.shape
    g = nx.Graph()
    free = ~b
    ys, xs = np.nonzero(free)
    g.add_nodes_from(zip(xs.tolist(), ys.tolist(), strict=True))
    edges: list[tuple[tuple[int, int], tuple[int, int], float]] = []
    for y, x in zip(ys.tolist(), xs.tolist(), strict=True):
        if x + 1 < w and free[y, x + 1]:
            edges.append(((x, y), (x + 1, y), 1.0))
        if y + 1 < h and free[y + 1, x]:
            edges.append(((x, y), (x, y + 1), 1.0))
            if x + 1 < w and free[y, x + 1] and free[y + 1, x + 1]:
                edges.append(((x, y), (x + 1, y + 1), SQRT2))
            if x >= 1 and free[y, x - 1] and free[y + 1, x - 1]:
                edges.append(((x, y), (x - 1, y + 1), SQRT2))
    g.add_weighted_edges_from(edges)
    return g


def octile(a: tuple[int, int], b: tuple[int, int]) -> float:
    """Octile distance (cells)."""
    dx, dy = abs(a[0] - b[0]), abs(a[1] - b[1])
    return max(dx, dy) + (SQRT2 - 1.0) * min(dx, dy)


def bench_astar(maps: list[str], rows_per_map: int) -> list[dict[str, Any]]:
    """Our A* vs networkx.astar_path on the same rows; returns one record per map."""
    out = []
    for name in maps:
        grid = read_map(MOVINGAI / f"{name}.map")
        scen = read_scenarios(MOVINGAI / f"{name}.map.scen")
        # Rows from the upper-middle buckets: long searches, but not the very longest.
        picks = np.linspace(len(scen) // 2, 3 * len(scen) // 4, rows_per_map).round().astype(int)
        rows = [scen[i] for i in picks]
        graph = GridGraph(grid, connectivity=8)
        t0 = time.perf_counter()
        G = nx_grid(grid)
        build_s = time.perf_counter() - t0
        ours_exp = nx_exp = 0
        ours_s = nx_s = 0.0
        for s in rows:
            t0 = time.perf_counter()
            res = astar(graph, s.start, s.goal)
            ours_s += time.perf_counter() - t0
            ours_exp += res.expansions
            t0 = time.perf_counter()
            p = nx.astar_path(G, s.start, s.goal, heuristic=octile, weight="weight")
            nx_s += time.perf_counter() - t0
            nx_len = nx.path_weight(G, p, "weight")
            if not (math.isclose(res.length, s.optimal, rel_tol=1e-5)):
                raise RuntimeError(f"{name} row {s.index}: ours {res.length} != {s.optimal}")
            if not math.isclose(nx_len, s.optimal, rel_tol=1e-5):
                raise RuntimeError(f"{name} row {s.index}: networkx {nx_len} != {s.optimal}")
            # Count networkx's expansions in a separate, untimed run.
            plain = G._adj
            G._adj = _CountingAdj(plain)
            _CountingAdj.lookups = 0
            try:
                nx.astar_path(G, s.start, s.goal, heuristic=octile, weight="weight")
            finally:
                G._adj = plain
            nx_exp += _CountingAdj.lookups
        out.append(
            {
                "map": name,
                "rows": [int(i) for i in picks],
                "ours_expansions": ours_exp,
                "ours_s": ours_s,
                "ours_exp_per_s": ours_exp / ours_s,
                "nx_expansions": nx_exp,
                "nx_s": nx_s,
                "nx_exp_per_s": nx_exp / nx_s,
                "nx_build_s": build_s,
                "time_speedup": nx_s / ours_s,
                "rate_speedup": (ours_exp / ours_s) / (nx_exp / nx_s),
            }
        )
        del G
    return out


def bench_explore(cases: list[tuple[str, int, int | None]], horizon: int) -> list[dict[str, Any]]:
    """Traverses per map: (map, number of start/goal pairs, step limit or None)."""
    out = []
    for name, pairs, limit in cases:
        grid = read_map(MOVINGAI / f"{name}.map")
        scen = read_scenarios(MOVINGAI / f"{name}.map.scen")
        picks = np.linspace(len(scen) // 2, len(scen) - 1, pairs).round().astype(int)
        rec: dict[str, Any] = {"map": name, "rows": [int(i) for i in picks], "max_steps": limit}
        for alg in ("astar", "lpastar", "dstar-lite"):
            exp = replans = steps = 0
            ms = 0.0
            statuses = []
            for i in picks:
                s = scen[i]
                r = explore(grid, s.start, s.goal, sensor_horizon=horizon, algorithm=alg,
                            max_steps=limit)  # fmt: skip
                exp += r.expansions
                ms += r.time_ms
                replans += r.replans
                steps += len(r.path) - 1
                statuses.append(r.status)
            rec[alg] = {
                "expansions": exp,
                "time_ms": ms,
                "replans": replans,
                "steps": steps,
                "statuses": statuses,
            }
        for alg in ("lpastar", "dstar-lite"):
            rec[alg]["expansions_vs_astar"] = rec[alg]["expansions"] / rec["astar"]["expansions"]
            rec[alg]["time_vs_astar"] = rec[alg]["time_ms"] / rec["astar"]["time_ms"]
        out.append(rec)
    return out


def main(argv: list[str]) -> None:
    """Run both benchmarks, print Markdown tables, write ``out/bench/grid.json``."""
    ap = argparse.ArgumentParser(prog="bench_grid", description=__doc__)
    ap.add_argument("--quick", action="store_true", help="fewer rows (a smoke run)")
    args = ap.parse_args(argv)
    if not (MOVINGAI / "arena.map").is_file():
        print(f"Moving AI files not found at {MOVINGAI}; nothing to benchmark")
        return
    rows = 1 if args.quick else 3
    maps512 = ["random512-10-0", "16room_000"] if args.quick else [
        "random512-10-0", "16room_000", "maze512-1-0"]  # fmt: skip
    t_all = time.perf_counter()
    astar_res = bench_astar(maps512, rows)
    print("### A* vs networkx.astar_path (8-connected, octile, same rows)\n")
    print("| map | rows | our expansions | our exp/s | nx expansions | nx exp/s | time speed-up "
          "| exp/s speed-up |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    for r in astar_res:
        print(
            f"| {r['map']} | {len(r['rows'])} | {r['ours_expansions']} | "
            f"{r['ours_exp_per_s']:,.0f} | {r['nx_expansions']} | {r['nx_exp_per_s']:,.0f} | "
            f"{r['time_speedup']:.1f}x | {r['rate_speedup']:.1f}x |"
        )
    pairs = 1 if args.quick else 3
    cases: list[tuple[str, int, int | None]] = [
        ("arena", pairs, None),
        ("den312d", pairs, None),
        ("16room_000", 1, 300 if not args.quick else 150),
        ("random512-10-0", 1, 300),
        ("maze512-1-0", 1, 300),
    ]
    explore_res = bench_explore(cases, horizon=10)
    print("\n### Unknown terrain, horizon 10: totals per map (A* = from scratch at each replan)\n")
    print("| map | pairs | steps | replans | A* exp | A* ms | LPA* exp | LPA* ms | D* Lite exp "
          "| D* Lite ms | D* Lite / A* exp | D* Lite / A* time |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in explore_res:
        a, lp, d = r["astar"], r["lpastar"], r["dstar-lite"]
        print(
            f"| {r['map']} | {len(r['rows'])} | {d['steps']} | {d['replans']} | "
            f"{a['expansions']} | {a['time_ms']:.0f} | {lp['expansions']} | {lp['time_ms']:.0f} | "
            f"{d['expansions']} | {d['time_ms']:.0f} | {d['expansions_vs_astar']:.1%} | "
            f"{d['time_vs_astar']:.1%} |"
        )
    tot = {alg: sum(r[alg]["expansions"] for r in explore_res) for alg in ("astar", "dstar-lite")}
    tms = {alg: sum(r[alg]["time_ms"] for r in explore_res) for alg in ("astar", "dstar-lite")}
    print(
        f"\nAll maps: D* Lite {tot['dstar-lite'] / tot['astar']:.1%} of A*'s expansions, "
        f"{tms['dstar-lite'] / tms['astar']:.1%} of its time. Wall time "
        f"{time.perf_counter() - t_all:.0f} s."
    )
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(
        json.dumps(
            {
                "machine": {"python": platform.python_version(), "cpu": platform.processor()},
                "astar_vs_networkx": astar_res,
                "explore": explore_res,
            },
            indent=1,
        )
        + "\n",
        encoding="utf-8",
    )
    print(f"\nwrote {OUT.relative_to(REPO)}")


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])
