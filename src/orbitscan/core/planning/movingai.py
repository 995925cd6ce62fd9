"""Moving AI Lab grid benchmark format: parse ``.map`` and ``.scen`` text and run scenarios.

Format (movingai.com/benchmarks/grids.html): a map starts with ``type octile``, ``height H``,
``width W``, ``map`` and H rows of W characters; '.' and 'G' are passable (also 'S', swamp, which
the octile maps treat as passable), '@', 'O', 'T' and 'W' are blocked. A scenario line is
``bucket map width height start_x start_y goal_x goal_y optimal_length`` with x the column and y
the row (row 0 is the first map line). Optimal lengths use octile moves (diagonal sqrt 2) with no
corner cutting. Reading the files is :mod:`orbitscan.io.obstacles`' job; this module only parses
text.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.planning.avoid.grid import GridPath, astar_grid

__all__ = [
    "MovingAIMap",
    "Scenario",
    "ScenarioResult",
    "parse_map",
    "parse_scenarios",
    "run_scenarios",
]

_PASSABLE = set(".GS")
_BLOCKED = set("@OTW")
# Size caps, checked before anything is allocated. The largest published maps are 1024 x 1024
# (street) and a few just over; A* in pure Python expands about 300,000 cells a second.
MAX_MAP_SIDE = 4096
MAX_MAP_CELLS = 2048 * 2048
MAX_SCENARIOS = 100_000


@dataclass(frozen=True, kw_only=True, slots=True)
class MovingAIMap:
    """A grid map: ``free`` (rows, cols) is True where passable."""

    free: NDArray[np.bool_]
    name: str = "map"

    @property
    def width(self) -> int:
        return int(self.free.shape[1])

    @property
    def height(self) -> int:
        return int(self.free.shape[0])


@dataclass(frozen=True, kw_only=True, slots=True)
class Scenario:
    """One scenario line: start and goal as (x = column, y = row) and the optimal length."""

    bucket: int
    map_name: str
    width: int
    height: int
    start_xy: tuple[int, int]
    goal_xy: tuple[int, int]
    optimal_length: float

    @property
    def reachable(self) -> bool:
        """GPPC files mark an unreachable goal with optimal length 0."""
        return self.optimal_length > 0 or self.start_xy == self.goal_xy


@dataclass(frozen=True, kw_only=True, slots=True)
class ScenarioResult:
    """A planner's cost on one scenario next to the optimal one."""

    scenario: Scenario
    cost: float
    ok: bool  # found a path whose cost matches the optimum within the file's precision

    @property
    def ratio(self) -> float:
        """Cost / optimal (1 for a correctly reported unreachable goal)."""
        if not self.scenario.reachable:
            return 1.0 if not math.isfinite(self.cost) else math.inf
        if self.scenario.optimal_length <= 0:
            return 1.0 if self.cost == 0 else math.inf
        return self.cost / self.scenario.optimal_length


def parse_map(text: str, *, name: str = "map") -> MovingAIMap:
    """Parse the text of a Moving AI ``.map`` file.

    >>> m = parse_map("type octile\\nheight 2\\nwidth 3\\nmap\\n..@\\n.T.\\n")
    >>> m.free.tolist()
    [[True, True, False], [True, False, True]]
    """
    lines = text.splitlines()
    header: dict[str, str] = {}
    i = 0
    while i < len(lines) and lines[i].strip().lower() != "map":
        parts = lines[i].split()
        if len(parts) == 2:
            header[parts[0].lower()] = parts[1]
        elif parts:
            raise ValueError(
                f"{name}: unexpected header line {lines[i]!r}; expected 'key value' or 'map'"
            )
        i += 1
    if i == len(lines):
        raise ValueError(f"{name}: no 'map' line; not a Moving AI .map file")
    if header.get("type", "octile") != "octile":
        raise ValueError(f"{name}: map type {header['type']!r} is not supported; only 'octile'")
    try:
        h = int(header["height"])
        w = int(header["width"])
    except (KeyError, ValueError) as exc:
        raise ValueError(f"{name}: header needs integer 'height' and 'width' lines") from exc
    if not (1 <= h <= MAX_MAP_SIDE and 1 <= w <= MAX_MAP_SIDE and h * w <= MAX_MAP_CELLS):
        raise ValueError(
            f"{name}: a {w} x {h} map is not accepted; accepted: width and height from 1 to "
            f"{MAX_MAP_SIDE}, at most {MAX_MAP_CELLS} cells"
        )
    rows = [ln.rstrip("\r\n") for ln in lines[i + 1 : i + 1 + h]]
    if len(rows) != h or any(len(r) < w for r in rows):
        raise ValueError(f"{name}: expected {h} rows of {w} characters after 'map'")
    # one code point per cell, checked and classified with numpy (a Python loop takes seconds)
    codes = np.frombuffer("".join(r[:w] for r in rows).encode("utf-32-le"), dtype=np.uint32)
    codes = codes.reshape(h, w)
    passable = np.isin(codes, [ord(c) for c in sorted(_PASSABLE)])
    known = passable | np.isin(codes, [ord(c) for c in sorted(_BLOCKED)])
    if not known.all():
        r, c = (int(v) for v in np.argwhere(~known)[0])
        raise ValueError(f"{name}: unknown terrain {rows[r][c]!r} at row {r}, column {c}")
    return MovingAIMap(free=passable, name=name)


def parse_scenarios(text: str, *, name: str = "scen") -> tuple[Scenario, ...]:
    """Parse the text of a ``.scen`` file (``version 1`` header optional; a line starting with
    ``//`` ends the scenarios, as some distributed files append a citation block).

    >>> s = parse_scenarios("version 1\\n0\\ta.map\\t3\\t2\\t0\\t0\\t2\\t1\\t2.41421356\\n")
    >>> s[0].start_xy, s[0].goal_xy, s[0].optimal_length
    ((0, 0), (2, 1), 2.41421356)
    """
    out: list[Scenario] = []
    for n, line in enumerate(text.splitlines(), start=1):
        if line.lstrip().startswith("//"):
            break
        if not line.strip() or line.lower().startswith("version"):
            continue
        if len(out) == MAX_SCENARIOS:
            raise ValueError(f"{name}: more than {MAX_SCENARIOS} scenarios; accepted: fewer")
        parts = line.split("\t") if "\t" in line else line.split()
        if len(parts) != 9:
            raise ValueError(
                f"{name}:{n}: expected 9 fields (bucket map w h sx sy gx gy opt), got {len(parts)}"
            )
        try:
            sc = Scenario(
                bucket=int(parts[0]),
                map_name=parts[1],
                width=int(parts[2]),
                height=int(parts[3]),
                start_xy=(int(parts[4]), int(parts[5])),
                goal_xy=(int(parts[6]), int(parts[7])),
                optimal_length=float(parts[8]),
            )
        except ValueError as exc:
            raise ValueError(f"{name}:{n}: bad number in {line.strip()[:80]!r}") from exc
        _check_scenario(sc, f"{name}:{n}")
        out.append(sc)
    return tuple(out)


def _check_scenario(sc: Scenario, where: str) -> None:
    """Sizes, cells inside the map and a finite optimal length (``nan`` parses as a float)."""
    if not (1 <= sc.width <= MAX_MAP_SIDE and 1 <= sc.height <= MAX_MAP_SIDE):
        raise ValueError(
            f"{where}: map size {sc.width} x {sc.height} is not accepted; accepted: 1 to "
            f"{MAX_MAP_SIDE} a side"
        )
    for label, (x, y) in (("start", sc.start_xy), ("goal", sc.goal_xy)):
        if not (0 <= x < sc.width and 0 <= y < sc.height):
            raise ValueError(
                f"{where}: {label} ({x}, {y}) is outside the {sc.width} x {sc.height} map"
            )
    if not (math.isfinite(sc.optimal_length) and sc.optimal_length >= 0):
        raise ValueError(
            f"{where}: optimal length {sc.optimal_length} is not accepted; accepted: a finite "
            "number >= 0"
        )


def run_scenarios(
    grid: MovingAIMap,
    scenarios: Sequence[Scenario],
    search: Callable[[NDArray[np.bool_], tuple[int, int], tuple[int, int]], GridPath] = astar_grid,
    *,
    tolerance: float = 1e-4,
) -> tuple[ScenarioResult, ...]:
    """Run each scenario with ``search`` (A* by default) and compare with the optimal length
    (relative ``tolerance``; the files print 8 significant digits). A scenario marked
    unreachable (length 0, start != goal) is ok when the search finds no path."""
    out = []
    for sc in scenarios:
        if (sc.width, sc.height) != (grid.width, grid.height):
            raise ValueError(
                f"scenario for a {sc.width}x{sc.height} map does not fit {grid.name} "
                f"({grid.width}x{grid.height})"
            )
        path = search(grid.free, (sc.start_xy[1], sc.start_xy[0]), (sc.goal_xy[1], sc.goal_xy[0]))
        if sc.reachable:
            ok = bool(path) and abs(path.cost - sc.optimal_length) <= tolerance * max(
                1.0, sc.optimal_length
            )
        else:
            ok = not path
        out.append(ScenarioResult(scenario=sc, cost=path.cost, ok=ok))
    return tuple(out)
