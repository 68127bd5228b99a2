"""Grid planners: A* against networkx, and incremental replanning against A* from scratch.

Run: ``.venv/bin/python -m bench.bench_grid [--quick]``. Prints Markdown tables and writes
``out/bench/grid.json``. Needs the Moving AI files in ``<repo>/../shared/movingai``.

1. A* on the 512 x 512 Moving AI maps, both backends (native C kernels and pure Python),
   against ``networkx.astar_path`` on the same 8-connected grid graph (same weights, same
   octile heuristic), same scenario rows, same run. networkx's expansions are counted by
   wrapping its adjacency map (``astar_path`` reads ``G._adj[u]`` once per expanded node) in a
   separate run, so its timed run is unmodified. The two backends must report the same
   expansions (checked).
2. Traverses of unknown terrain with a sensor horizon of 10 cells, for each backend and each
   replanning policy: total expansions and planning time (CPU and wall) of D* Lite and LPA*
   against A* from scratch at every search. The policy decides *when* a search runs and is the
   same for all three algorithms (``hierplan.grid.explore``): ``invalidated`` (the headline,
   the usual repeated-A* baseline: search again only when a newly sensed obstacle breaks a
   remaining move of the plan; otherwise the plan is provably still optimal, so A* is not made
   to search for nothing) and ``changed`` (search after every change of the learned map, the
   D* Lite paper's loop; it makes repeated A* do searches whose answer it already has).
   Expansions count the same thing for all three: vertices taken off the open list and
   processed (A*: closed; LPA*/D* Lite: made consistent or raised), re-queues of stale keys
   and A*'s goal pop not counted, the first search included. "first" is the first search
   alone (A* forward from the robot, D* Lite backward from the goal, on what the robot sees at
   the start). Each traverse is timed ``repeats`` times (the same for every algorithm of a
   backend, the algorithms interleaved) and the fastest run counts (wall and CPU separately),
   which filters out most of the load of the shared machine; expansions are deterministic and
   must agree between the backends (checked).
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import platform
import time
from pathlib import Path
from typing import Any

import networkx as nx
import numpy as np

from hierplan.grid import (
    REPLAN_POLICIES,
    Explorer,
    GridGraph,
    OccupancyGrid,
    astar,
    explore,
    read_map,
    read_scenarios,
    resolve_backend,
)

REPO = Path(__file__).resolve().parent.parent
MOVINGAI = REPO.parent / "shared" / "movingai"
OUT = REPO / "out" / "bench" / "grid.json"
SQRT2 = math.sqrt(2.0)
BACKENDS = ("native", "python")
HEURISTICS = ("octile", "euclidean")
ALGS = ("astar", "lpastar", "dstar-lite")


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
    """Both backends' A* vs networkx.astar_path on the same rows; one record per map."""
    out = []
    for name in maps:
        grid = read_map(MOVINGAI / f"{name}.map")
        scen = read_scenarios(MOVINGAI / f"{name}.map.scen")
        # Rows from the upper-middle buckets: long searches, but not the very longest.
        picks = np.linspace(len(scen) // 2, 3 * len(scen) // 4, rows_per_map).round().astype(int)
        rows = [scen[i] for i in picks]
        graph = GridGraph(grid, connectivity=8)
        astar(graph, rows[0].start, rows[0].start, "native")  # load the library, untimed
        t0 = time.perf_counter()
        G = nx_grid(grid)
        build_s = time.perf_counter() - t0
        exp = dict.fromkeys(BACKENDS, 0)
        secs = dict.fromkeys(BACKENDS, 0.0)
        nx_exp = 0
        nx_s = 0.0
        for s in rows:
            for be in BACKENDS:
                t0 = time.perf_counter()
                res = astar(graph, s.start, s.goal, be)
                secs[be] += time.perf_counter() - t0
                exp[be] += res.expansions
                if not math.isclose(res.length, s.optimal, rel_tol=1e-5):
                    raise RuntimeError(f"{name} row {s.index} ({be}): {res.length} != {s.optimal}")
            if exp["native"] != exp["python"]:
                raise RuntimeError(f"{name} row {s.index}: the backends' expansions differ")
            t0 = time.perf_counter()
            p = nx.astar_path(G, s.start, s.goal, heuristic=octile, weight="weight")
            nx_s += time.perf_counter() - t0
            nx_len = nx.path_weight(G, p, "weight")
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
        rec: dict[str, Any] = {
            "map": name,
            "rows": [int(i) for i in picks],
            "expansions": exp["native"],
            "nx_expansions": nx_exp,
            "nx_s": nx_s,
            "nx_exp_per_s": nx_exp / nx_s,
            "nx_build_s": build_s,
        }
        for be in BACKENDS:
            rec[be] = {
                "s": secs[be],
                "exp_per_s": exp[be] / secs[be],
                "time_speedup_vs_nx": nx_s / secs[be],
                "rate_speedup_vs_nx": (exp[be] / secs[be]) / (nx_exp / nx_s),
            }
        rec["native_vs_python_time"] = secs["python"] / secs["native"]
        out.append(rec)
        del G
    return out


def first_search(grid: OccupancyGrid, start: tuple[int, int], goal: tuple[int, int],
                 alg: str, heuristic: str) -> int:  # fmt: skip
    """Expansions of the first search of a traverse (what the robot sees at the start)."""
    ex = Explorer(grid.width, grid.height, goal, start, algorithm=alg, heuristic=heuristic,
                  backend="native")  # fmt: skip
    ex.sense(grid.blocked, start, 10)
    ex.plan()
    return ex.expansions


def bench_explore(
    cases: list[tuple[str, int, int | None]],
    horizon: int,
    repeats: dict[str, int],
    heuristic: str,
    backends: tuple[str, ...],
) -> list[dict[str, Any]]:
    """Traverses per map, policy and backend: (map, start/goal pairs, step limit or None)."""
    out = []
    for name, pairs, limit in cases:
        grid = read_map(MOVINGAI / f"{name}.map")
        scen = read_scenarios(MOVINGAI / f"{name}.map.scen")
        picks = np.linspace(len(scen) // 2, len(scen) - 1, pairs).round().astype(int)
        firsts = {
            alg: sum(first_search(grid, scen[i].start, scen[i].goal, alg, heuristic) for i in picks)
            for alg in ALGS
        }
        for policy in REPLAN_POLICIES:
            for be in backends:
                rec: dict[str, Any] = {
                    "map": name,
                    "heuristic": heuristic,
                    "replan": policy,
                    "backend": be,
                    "rows": [int(i) for i in picks],
                    "max_steps": limit,
                    "repeats": repeats[be],
                }
                # Repetitions interleave the algorithms (A*, LPA*, D* Lite, A*, ...) so that a
                # change of the machine's load hits all of them alike; the fastest run counts.
                best = {(int(i), alg): math.inf for i in picks for alg in ALGS}
                best_cpu = dict(best)
                runs: dict[tuple[int, str], Any] = {}
                for i in picks:
                    s = scen[i]
                    for _ in range(repeats[be]):
                        for alg in ALGS:
                            r = explore(grid, s.start, s.goal, sensor_horizon=horizon,
                                        algorithm=alg, heuristic=heuristic, max_steps=limit,
                                        backend=be, replan=policy)  # fmt: skip
                            best[int(i), alg] = min(best[int(i), alg], r.time_ms)
                            best_cpu[int(i), alg] = min(best_cpu[int(i), alg], r.cpu_ms)
                            runs[int(i), alg] = r
                for alg in ALGS:
                    mine = [runs[int(i), alg] for i in picks]
                    exp = sum(r.expansions for r in mine)
                    ms = sum(best[int(i), alg] for i in picks)
                    cpu = sum(best_cpu[int(i), alg] for i in picks)
                    replans = sum(r.replans for r in mine)
                    searches = replans + len(picks)
                    rec[alg] = {
                        "expansions": exp,
                        "first_search_expansions": firsts[alg],
                        "time_ms": ms,
                        "cpu_ms": cpu,
                        "replans": replans,
                        "searches": searches,
                        "expansions_per_search": exp / searches,
                        "ms_per_search": ms / searches,
                        "steps": sum(len(r.path) - 1 for r in mine),
                        "statuses": [r.status for r in mine],
                    }
                for alg in ("lpastar", "dstar-lite"):
                    a = rec["astar"]
                    rec[alg]["expansions_vs_astar"] = rec[alg]["expansions"] / a["expansions"]
                    rec[alg]["time_vs_astar"] = rec[alg]["time_ms"] / a["time_ms"]
                    rec[alg]["cpu_vs_astar"] = rec[alg]["cpu_ms"] / a["cpu_ms"]
                    rec[alg]["first_vs_astar_total"] = firsts[alg] / a["expansions"]
                out.append(rec)
            mine = out[-len(backends) :]
            for alg in ALGS:
                if len({r[alg]["expansions"] for r in mine}) > 1:
                    raise RuntimeError(f"{name} {policy} {alg}: the backends' expansions differ")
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
    resolve_backend("native")  # fail now, not after a minute, when the library is missing
    t_all = time.perf_counter()
    astar_res = bench_astar(maps512, rows)
    print("### A* vs networkx.astar_path (8-connected, octile, same rows)\n")
    print("| map | rows | expansions (both backends) | nx expansions | nx exp/s "
          "| Python exp/s | Python vs nx | native exp/s | native vs nx | native vs Python |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in astar_res:
        py, nat = r["python"], r["native"]
        print(
            f"| {r['map']} | {len(r['rows'])} | {r['expansions']} | {r['nx_expansions']} | "
            f"{r['nx_exp_per_s']:,.0f} | {py['exp_per_s']:,.0f} | "
            f"{py['time_speedup_vs_nx']:.1f}x | {nat['exp_per_s']:,.0f} | "
            f"{nat['time_speedup_vs_nx']:.1f}x | {r['native_vs_python_time']:.1f}x |"
        )
    print("\n(speed-ups are ratios of total time over the same rows)")
    small, large = (1, 1) if args.quick else (10, 3)
    cases: list[tuple[str, int, int | None]] = [
        ("arena", small, None),
        ("den312d", small, None),
        ("16room_000", large, 300 if not args.quick else 150),
        ("random512-10-0", large, 300),
        ("maze512-1-0", large, 300),
    ]
    repeats = {"native": 1 if args.quick else 5, "python": 1}
    # The paper's heuristic is Euclidean; octile is exact on an empty 8-connected grid. Pure
    # Python runs the octile traverses only (Euclidean A* makes millions of expansions per
    # traverse there; the backends' identical counts are also a test, test_native.py).
    explore_res: list[dict[str, Any]] = []
    for heuristic, backends in (("octile", BACKENDS), ("euclidean", ("native",))):
        explore_res += bench_explore(cases, 10, repeats, heuristic, backends)
    for heuristic, policy in itertools.product(HEURISTICS, REPLAN_POLICIES):
        print(f"\n### Unknown terrain, horizon 10, {heuristic} heuristic, replan={policy}: "
              "totals per map (A* = from scratch at each search)\n")  # fmt: skip
        print("| map | backend | pairs | steps A* / D* Lite | searches A* / D* Lite | A* exp "
              "| A* first | A* CPU ms | A* wall ms | LPA* exp | LPA* CPU ms | D* Lite exp "
              "| D* Lite first | D* Lite CPU ms | D* Lite wall ms | D* Lite / A* exp "
              "| D* Lite / A* CPU | D* Lite / A* wall |")  # fmt: skip
        print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
        runs = [r for r in explore_res if (r["heuristic"], r["replan"]) == (heuristic, policy)]
        for r in runs:
            a, lp, d = r["astar"], r["lpastar"], r["dstar-lite"]
            print(
                f"| {r['map']} | {r['backend']} | {len(r['rows'])} | {a['steps']} / "
                f"{d['steps']} | {a['searches']} / {d['searches']} | {a['expansions']} | "
                f"{a['first_search_expansions']} | {a['cpu_ms']:.1f} | {a['time_ms']:.1f} | "
                f"{lp['expansions']} | {lp['cpu_ms']:.1f} | {d['expansions']} | "
                f"{d['first_search_expansions']} | {d['cpu_ms']:.1f} | {d['time_ms']:.1f} | "
                f"{d['expansions_vs_astar']:.1%} | {d['cpu_vs_astar']:.1%} | "
                f"{d['time_vs_astar']:.1%} |"
            )
        for be in sorted({r["backend"] for r in runs}):
            mine = [r for r in runs if r["backend"] == be]
            print(f"\nAll maps, {heuristic}, {policy}, {be} (timing: best of {repeats[be]} per "
                  "traverse):")  # fmt: skip
            for alg in ("lpastar", "dstar-lite"):
                ratio = {
                    key: sum(r[alg][key] for r in mine) / sum(r["astar"][key] for r in mine)
                    for key in ("expansions", "cpu_ms", "time_ms")
                }
                print(
                    f"- {alg}: {ratio['expansions']:.1%} of A*'s expansions, "
                    f"{ratio['cpu_ms']:.1%} of its CPU time, {ratio['time_ms']:.1%} of its wall"
                )
    try:
        load = " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        load = "unknown"
    print(f"\nWall time {time.perf_counter() - t_all:.0f} s; load average {load}.")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(
        json.dumps(
            {
                "machine": {
                    "python": platform.python_version(),
                    "cpu": platform.processor(),
                    "load_average_at_end": load,
                },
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
