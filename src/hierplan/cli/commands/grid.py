"""``hierplan grid MAP.map SCEN.scen``: run Moving AI scenarios and compare with the optima."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from hierplan.cli import EXIT_INVALID, EXIT_NO_ANSWER, EXIT_OK
from hierplan.grid import (
    ALGORITHMS,
    BACKENDS,
    GridError,
    GridGraph,
    check_scenarios,
    read_map,
    read_scenarios,
    resolve_backend,
    shortest_path,
)

#: Relative tolerance against the published optimum. The .scen files print 6 significant
#: digits, so a correct length can differ from the printed one by up to 5e-6 relative.
REL_TOL = 1e-5


def register(sub: Any) -> None:
    """Add the ``grid`` subcommand."""
    p: argparse.ArgumentParser = sub.add_parser(
        "grid",
        help="run Moving AI grid scenarios with A*, LPA* or D* Lite",
        description=(
            "Solve the scenarios of a version-1 Moving AI .scen file on the .map given (whatever "
            "the map column of the .scen says) with 8-connected moves (cost 1 and sqrt(2), no "
            "corner cutting) and compare each length with the published optimum (relative "
            f"tolerance {REL_TOL:g}; the files print 6 significant digits). Exit 0 when every "
            "row matches, 1 when some row does not, 2 on a malformed file."
        ),
    )
    p.add_argument("map", help="Moving AI .map file")
    p.add_argument("scen", help="Moving AI version-1 .scen file for that map")
    p.add_argument("--algorithm", choices=ALGORITHMS, default="astar", help="search algorithm")
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default="auto",
        help="native C kernels, pure Python, or auto (native when the library is built)",
    )
    p.add_argument("--every", type=int, default=1, metavar="K", help="take every K-th row")
    p.add_argument("--limit", type=int, default=None, metavar="N", help="at most N rows")
    p.add_argument("--json", type=Path, default=None, metavar="OUT", help="write results here")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the scenarios; print a summary, optionally write JSON."""
    if args.every < 1:
        print("hierplan grid: error: --every must be >= 1", file=sys.stderr)
        return EXIT_INVALID
    if args.limit is not None and args.limit < 0:
        print("hierplan grid: error: --limit must be >= 0", file=sys.stderr)
        return EXIT_INVALID
    try:
        backend = resolve_backend(args.backend)
        grid = read_map(args.map)
        scenarios = read_scenarios(args.scen)
        check_scenarios(scenarios, grid, name=str(args.scen))
    except GridError as exc:
        print(f"hierplan grid: error: {exc}", file=sys.stderr)
        return EXIT_INVALID
    rows = scenarios[:: args.every]
    if args.limit is not None:
        rows = rows[: args.limit]
    graph = GridGraph(grid, connectivity=8)
    results: list[dict[str, Any]] = []
    mismatches = 0
    total_exp = 0
    total_s = 0.0
    for s in rows:
        t0 = time.perf_counter()
        res = shortest_path(graph, s.start, s.goal, args.algorithm, backend)
        dt = time.perf_counter() - t0
        total_exp += res.expansions
        total_s += dt
        length = res.length if res.found else None
        ok = length is not None and math.isclose(length, s.optimal, rel_tol=REL_TOL, abs_tol=1e-9)
        mismatches += not ok
        results.append(
            {
                "index": s.index,
                "bucket": s.bucket,
                "start": list(s.start),
                "goal": list(s.goal),
                "length": length,
                "optimal": s.optimal,
                "expansions": res.expansions,
                "time_ms": 1e3 * dt,
                "matches": ok,
            }
        )
    summary = {
        "rows": len(results),
        "matched": len(results) - mismatches,
        "mismatched": mismatches,
        "rel_tol": REL_TOL,
        "expansions": total_exp,
        "time_ms": 1e3 * total_s,
        "expansions_per_s": total_exp / total_s if total_s > 0 else None,
    }
    out = {
        "map": str(args.map),
        "algorithm": args.algorithm,
        "backend": backend,
        "results": results,
        "summary": summary,
    }
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1) + "\n", encoding="utf-8")
    print(
        f"{args.algorithm} ({backend}) on {args.map}: {summary['matched']}/{summary['rows']} rows match the "
        f"published optimum (rel tol {REL_TOL:g}); {total_exp} expansions in "
        f"{1e3 * total_s:.1f} ms"
    )
    for r in results:
        if not r["matches"]:
            print(
                f"  row {r['index']}: length {r['length']} != optimal {r['optimal']}",
                file=sys.stderr,
            )
    return EXIT_OK if mismatches == 0 else EXIT_NO_ANSWER
