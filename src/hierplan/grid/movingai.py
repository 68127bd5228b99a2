"""Moving AI benchmark files: ``.map`` grids and version-1 ``.scen`` scenario lists.

Map format: ``type <name>``, ``height H``, ``width W``, ``map``, then H rows of W characters.
Passable: ``.`` ``G`` ``S``; blocked: ``@`` ``O`` ``T`` ``W``. Cell (0, 0) is the upper-left,
``x`` is the column and ``y`` the row.

Scenario format: ``version 1``, then one tab-separated row per problem: bucket, map, map width,
map height, start x, start y, goal x, goal y, optimal length (8-connected, no corner cutting).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hierplan.grid.errors import MapFormatError, ScenarioFormatError
from hierplan.grid.occupancy import OccupancyGrid

__all__ = [
    "BLOCKED_CHARS",
    "PASSABLE_CHARS",
    "Scenario",
    "check_scenarios",
    "parse_map",
    "parse_scenarios",
    "read_map",
    "read_scenarios",
    "write_map",
]

PASSABLE_CHARS = ".GS"
BLOCKED_CHARS = "@OTW"


@dataclass(frozen=True)
class Scenario:
    """One scenario row: ``index`` is its 0-based number among the rows, ``line`` its line."""

    index: int
    line: int
    bucket: int
    map_name: str
    width: int
    height: int
    start: tuple[int, int]
    goal: tuple[int, int]
    optimal: float


def _read_text(path: Path, error: type[MapFormatError | ScenarioFormatError]) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{path}: cannot read: {exc}") from exc


def _header_int(lines: list[str], i: int, key: str, name: str) -> int:
    if i >= len(lines):
        raise MapFormatError(f"{name}: line {i + 1}: missing '{key} N' header")
    parts = lines[i].split()
    if len(parts) != 2 or parts[0] != key:
        raise MapFormatError(f"{name}: line {i + 1}: expected '{key} N', got {lines[i]!r}")
    try:
        v = int(parts[1])
    except ValueError:
        raise MapFormatError(
            f"{name}: line {i + 1}: {key} must be an integer, got {parts[1]!r}"
        ) from None
    if v < 1:
        raise MapFormatError(f"{name}: line {i + 1}: {key} must be >= 1, got {v}")
    return v


def parse_map(text: str, name: str = "<map>") -> OccupancyGrid:
    """Parse the text of a Moving AI ``.map`` file.

    Raises:
        MapFormatError: a bad header, a row of the wrong length, an unknown character, too few
            or too many rows; the message gives the line number (1-based).
    """
    lines = text.splitlines()
    if not lines or not lines[0].split() or lines[0].split()[0] != "type":
        got = lines[0] if lines else "an empty file"
        raise MapFormatError(f"{name}: line 1: expected 'type octile', got {got!r}")
    if len(lines[0].split()) != 2:
        raise MapFormatError(f"{name}: line 1: expected 'type <name>', got {lines[0]!r}")
    height = _header_int(lines, 1, "height", name)
    width = _header_int(lines, 2, "width", name)
    if len(lines) < 4 or lines[3].strip() != "map":
        got = lines[3] if len(lines) > 3 else "end of file"
        raise MapFormatError(f"{name}: line 4: expected 'map', got {got!r}")
    rows = lines[4 : 4 + height]
    if len(rows) < height:
        raise MapFormatError(
            f"{name}: line {4 + len(rows) + 1}: expected {height} map rows, file ends after "
            f"{len(rows)}"
        )
    allowed = set(PASSABLE_CHARS + BLOCKED_CHARS)
    blocked = np.zeros((height, width), dtype=np.bool_)
    for r, row in enumerate(rows):
        lineno = 5 + r
        row = row.rstrip("\r")
        if len(row) != width:
            raise MapFormatError(
                f"{name}: line {lineno}: expected {width} characters, got {len(row)}"
            )
        bad = set(row) - allowed
        if bad:
            ch = min(bad)
            col = row.index(ch)
            raise MapFormatError(
                f"{name}: line {lineno}: unknown map character {ch!r} at column {col} "
                f"(passable {PASSABLE_CHARS!r}, blocked {BLOCKED_CHARS!r})"
            )
        blocked[r] = [c in BLOCKED_CHARS for c in row]
    for k, extra in enumerate(lines[4 + height :]):
        if extra.strip():
            raise MapFormatError(
                f"{name}: line {5 + height + k}: unexpected content after the {height} map rows"
            )
    return OccupancyGrid(blocked)


def read_map(path: str | Path) -> OccupancyGrid:
    """Read a Moving AI ``.map`` file.

    Raises:
        MapFormatError: the file is missing, unreadable or malformed (with the line number).
    """
    p = Path(path)
    return parse_map(_read_text(p, MapFormatError), name=str(p))


def write_map(grid: OccupancyGrid, path: str | Path) -> None:
    """Write ``grid`` as a Moving AI ``.map`` (``.`` free, ``@`` blocked)."""
    rows = ["".join("@" if b else "." for b in row) for row in grid.blocked]
    text = f"type octile\nheight {grid.height}\nwidth {grid.width}\nmap\n" + "\n".join(rows)
    Path(path).write_text(text + "\n", encoding="utf-8")


def parse_scenarios(text: str, name: str = "<scen>") -> list[Scenario]:
    """Parse a version-1 Moving AI ``.scen`` file.

    Raises:
        ScenarioFormatError: a missing ``version 1`` line, a row without 9 fields, a field that
            is not a number, a negative coordinate or a non-finite or negative optimum; the
            message gives the line number (1-based).
    """
    lines = text.splitlines()
    head = lines[0].split() if lines else []
    if len(head) != 2 or head[0] != "version":
        got = lines[0] if lines else "an empty file"
        raise ScenarioFormatError(f"{name}: line 1: expected 'version 1', got {got!r}")
    try:
        version = float(head[1])
    except ValueError:
        version = math.nan
    if version != 1.0:
        raise ScenarioFormatError(
            f"{name}: line 1: only version 1 scenario files are supported, got {head[1]!r}"
        )
    out: list[Scenario] = []
    for k, raw in enumerate(lines[1:]):
        lineno = k + 2
        if not raw.strip():
            continue
        fields = raw.split("\t") if "\t" in raw else raw.split()
        fields = [f.strip() for f in fields]
        if len(fields) != 9:
            raise ScenarioFormatError(
                f"{name}: line {lineno}: expected 9 tab-separated fields, got {len(fields)}"
            )
        labels = ("bucket", "map width", "map height", "start x", "start y", "goal x", "goal y")
        ints: list[int] = []
        for label, f in zip(labels, [fields[0], *fields[2:8]], strict=True):
            try:
                v = int(f)
            except ValueError:
                raise ScenarioFormatError(
                    f"{name}: line {lineno}: {label} must be an integer, got {f!r}"
                ) from None
            if v < 0:
                raise ScenarioFormatError(f"{name}: line {lineno}: {label} must be >= 0, got {v}")
            ints.append(v)
        try:
            optimal = float(fields[8])
        except ValueError:
            raise ScenarioFormatError(
                f"{name}: line {lineno}: optimal length must be a number, got {fields[8]!r}"
            ) from None
        if not math.isfinite(optimal) or optimal < 0:
            raise ScenarioFormatError(
                f"{name}: line {lineno}: optimal length must be finite and >= 0, got {fields[8]!r}"
            )
        bucket, w, h, sx, sy, gx, gy = ints
        out.append(
            Scenario(
                index=len(out),
                line=lineno,
                bucket=bucket,
                map_name=fields[1],
                width=w,
                height=h,
                start=(sx, sy),
                goal=(gx, gy),
                optimal=optimal,
            )
        )
    return out


def read_scenarios(path: str | Path) -> list[Scenario]:
    """Read a version-1 Moving AI ``.scen`` file.

    Raises:
        ScenarioFormatError: the file is missing, unreadable or malformed (with the line number).
    """
    p = Path(path)
    return parse_scenarios(_read_text(p, ScenarioFormatError), name=str(p))


def check_scenarios(scenarios: list[Scenario], grid: OccupancyGrid, name: str = "<scen>") -> None:
    """Check that every scenario fits ``grid``: same size, start and goal on free cells.

    Raises:
        ScenarioFormatError: naming the line of the first scenario that does not fit.
    """
    for s in scenarios:
        if (s.width, s.height) != (grid.width, grid.height):
            raise ScenarioFormatError(
                f"{name}: line {s.line}: scenario is for a {s.width} x {s.height} map, the map "
                f"given is {grid.width} x {grid.height}"
            )
        for label, c in (("start", s.start), ("goal", s.goal)):
            if not grid.inside(c):
                raise ScenarioFormatError(
                    f"{name}: line {s.line}: {label} ({c[0]}, {c[1]}) is outside the map"
                )
            if not grid.is_free(c):
                raise ScenarioFormatError(
                    f"{name}: line {s.line}: {label} ({c[0]}, {c[1]}) is a blocked cell"
                )
