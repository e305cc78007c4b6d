"""Test support: calling planners directly, building grids and wire maps, and small
independent readers of the shared data files (Moving AI maps and scenarios, PGM)."""

from __future__ import annotations

import base64
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy import ndimage

from wayplan.grid import FREE, LETHAL, Grid
from wayplan.planners import registry
from wayplan.planners.base import GridProblem, PlannerOutput, Termination

GENEROUS_DEADLINE_MS = 120_000.0
UNLIMITED = 10**12


def solve(
    planner: str,
    grid: Grid,
    start: tuple[int, int],
    goal: tuple[int, int],
    *,
    cost_scale: float = 1.0,
    traversable: np.ndarray | None = None,
    deadline_ms: float = GENEROUS_DEADLINE_MS,
    max_expansions: int = UNLIMITED,
    **options,
) -> PlannerOutput:
    """Run one registered planner on a grid, bypassing the engine."""
    spec = registry.get(planner)
    mask = grid.traversable() if traversable is None else traversable
    problem = GridProblem(grid, mask, tuple(start), tuple(goal), cost_scale)
    return spec.solve(
        problem, spec.options(**options), Termination.after(deadline_ms, max_expansions)
    )


def solve_case(planner: str, case, goal: tuple[int, int] | None = None, **options) -> PlannerOutput:
    """``solve`` on a generated ``reference.strategies.Case`` (its grid, traversable mask,
    cost scale, start and goal unless ``goal`` is given)."""
    return solve(
        planner,
        case.grid,
        case.start,
        case.goal if goal is None else goal,
        cost_scale=case.cost_scale,
        traversable=case.traversable,
        **options,
    )


def grid_planners() -> list[str]:
    return [spec.name for spec in registry.all_planners() if "grid" in spec.map_kinds]


def graph_planners() -> list[str]:
    return [spec.name for spec in registry.all_planners() if "graph" in spec.map_kinds]


def random_cost(
    rng: np.random.Generator, width: int, height: int, density: float, *, costs: bool
) -> np.ndarray:
    """A uint8 cost array: LETHAL with probability ``density``, else free or (``costs``)
    a random traversal cost 0..252."""
    blocked = rng.random((height, width)) < density
    values = (
        rng.integers(0, 253, size=(height, width))
        if costs
        else np.zeros((height, width), dtype=np.int64)
    )
    return np.where(blocked, LETHAL, values).astype(np.uint8)


def free_cells(traversable: np.ndarray) -> list[tuple[int, int]]:
    ys, xs = np.nonzero(traversable)
    return [(int(x), int(y)) for x, y in zip(xs, ys, strict=True)]


def b64(data: bytes) -> str:
    return base64.b64encode(data).decode("ascii")


def costmap_spec(
    cost: np.ndarray,
    *,
    resolution: float = 1.0,
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> dict:
    """A ``costmap`` wire map whose values are the Grid costs themselves (row 0 = y 0)."""
    cost = np.ascontiguousarray(cost, dtype=np.uint8)
    return {
        "kind": "costmap",
        "width": int(cost.shape[1]),
        "height": int(cost.shape[0]),
        "resolution": resolution,
        "origin": {"x": origin[0], "y": origin[1], "yaw": origin[2]},
        "encoding": "base64",
        "data": b64(cost.tobytes()),
    }


def open_cost(width: int, height: int) -> np.ndarray:
    return np.full((height, width), FREE, dtype=np.uint8)


# ------------------------------------------------------------------ Moving AI


def read_movingai(path: Path) -> np.ndarray:
    """An independent ``.map`` reader: traversable mask ``[y, x]``, first text row y = 0.

    Only '.' and 'G' (and 'S') are passable; CRLF and a missing final newline are fine.
    """
    lines = path.read_bytes().decode("ascii").splitlines()
    header = dict(line.split(maxsplit=1) for line in lines[:3])
    assert lines[3].strip() == "map", f"{path.name}: 4th line is {lines[3]!r}"
    height, width = int(header["height"]), int(header["width"])
    rows = lines[4 : 4 + height]
    assert len(rows) == height and all(len(row) == width for row in rows), path.name
    return np.array([[ch in ".GS" for ch in row] for row in rows], dtype=bool)


@dataclass(frozen=True)
class Scenario:
    line: int
    bucket: int
    map_name: str
    width: int
    height: int
    start: tuple[int, int]
    goal: tuple[int, int]
    optimal: float


def read_scenarios(path: Path) -> list[Scenario]:
    lines = path.read_text().splitlines()
    assert lines[0].split() == ["version", "1"], f"{path.name}: {lines[0]!r}"
    scenarios = []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        fields = line.split("\t")
        assert len(fields) == 9, f"{path.name}:{number}: {line!r}"
        bucket, map_path, w, h, sx, sy, gx, gy, optimal = fields
        scenarios.append(
            Scenario(
                number,
                int(bucket),
                Path(map_path).name,
                int(w),
                int(h),
                (int(sx), int(sy)),
                (int(gx), int(gy)),
                float(optimal),
            )
        )
    return scenarios


def even_sample(items: list, count: int) -> list:
    """``count`` items spread evenly over ``items`` (all buckets, first and last included);
    deterministic, so every run checks the same lines."""
    if len(items) <= count:
        return list(items)
    picks = np.unique(np.linspace(0, len(items) - 1, count).round().astype(int))
    return [items[i] for i in picks]


def movingai_tolerance(optimal: float, width: int, height: int) -> float:
    """SOURCE.md: about 1e-5 relative (the files print ~6 significant digits); 0.005
    absolute is enough on the 768 x 768 map."""
    tolerance = 1e-5 * optimal
    if max(width, height) >= 768:
        tolerance = max(tolerance, 0.005)
    return max(tolerance, 1e-9)


# ------------------------------------------------------------------------ PGM


def read_pgm(path: Path) -> np.ndarray:
    """An independent P5/P2 reader (comments allowed): pixel rows top to bottom."""
    data = path.read_bytes()
    tokens: list[bytes] = []
    i = 0
    while len(tokens) < 4:
        if data[i : i + 1] == b"#":
            i = data.index(b"\n", i) + 1
        elif data[i : i + 1].isspace():
            i += 1
        else:
            j = i
            while not data[j : j + 1].isspace() and data[j : j + 1] != b"#":
                j += 1
            tokens.append(data[i:j])
            i = j
    magic, width, height, maxval = tokens[0], int(tokens[1]), int(tokens[2]), int(tokens[3])
    assert maxval == 255, f"{path.name}: maxval {maxval}"
    if magic == b"P5":
        pixels = np.frombuffer(data, dtype=np.uint8, count=width * height, offset=i + 1)
    else:
        assert magic == b"P2", magic
        pixels = np.array(data[i:].split(), dtype=np.uint8)[: width * height]
    return pixels.reshape(height, width)


def read_map_yaml(path: Path) -> dict:
    return yaml.safe_load(path.read_text())


class Nav2Map:
    """A map_server map read independently: YAML by yaml, pixels by a tiny PGM reader."""

    def __init__(self, yaml_path: Path) -> None:
        self.yaml_path = yaml_path
        self.meta = read_map_yaml(yaml_path)
        pixels = read_pgm(yaml_path.parent / self.meta["image"])
        assert self.meta.get("mode", "trinary") == "trinary" and not self.meta["negate"]
        p = (255.0 - pixels) / 255.0
        self.free = (p <= self.meta["free_thresh"])[::-1]  # row 0 = bottom = y 0
        self.height, self.width = self.free.shape
        self.resolution = float(self.meta["resolution"])
        self.origin = [float(v) for v in self.meta["origin"]]
        assert self.origin[2] == 0.0

    def world(self, cell: tuple[int, int]) -> tuple[float, float]:
        return (
            self.origin[0] + (cell[0] + 0.5) * self.resolution,
            self.origin[1] + (cell[1] + 0.5) * self.resolution,
        )

    def far_apart_free_cells(self) -> tuple[tuple[int, int], tuple[int, int]]:
        """Two cells of the largest 4-connected free region (so a path exists under any
        diagonal rule), chosen at opposite ends of it, each with free neighbours."""
        core = ndimage.binary_erosion(self.free, structure=np.ones((3, 3)))
        labels, _ = ndimage.label(self.free)
        sizes = np.bincount(labels.ravel())
        sizes[0] = 0
        region = (labels == np.argmax(sizes)) & core
        ys, xs = np.nonzero(region)
        first, last = np.argmin(xs + ys), np.argmax(xs + ys)
        return (int(xs[first]), int(ys[first])), (int(xs[last]), int(ys[last]))

    def spec(self) -> dict:
        image = (self.yaml_path.parent / self.meta["image"]).read_bytes()
        return {"kind": "map_server", "yaml": self.yaml_path.read_text(), "image": b64(image)}


def memory_of(token: str) -> dict[str, Any]:
    """The avoider memory inside a step's state token (signed, not encrypted)."""
    payload = json.loads(base64.urlsafe_b64decode(token.split(".")[1] + "=="))
    return payload["s"]
