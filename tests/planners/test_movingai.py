"""Moving AI benchmark scenarios x planners: optimal costs, legal paths, honest costs.

Every scenario line of arena, den312d and Berlin_0_256, and an even sample of 200 lines
(every bucket, first and last line included) of each other map, run through A*
(epsilon 1, octile, 8-connected, no corner cutting: the benchmark's rule) and Dijkstra
directly on the planner, with the map read by an independent reader in the test. A few
lines per map also go through the engine end to end, with the map as a ``movingai`` spec.
"""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from reference import naive
from reference.support import (
    Scenario,
    even_sample,
    movingai_tolerance,
    read_movingai,
    read_scenarios,
    solve,
)

from wayplan.errors import PlanStatus
from wayplan.grid import FREE, LETHAL, Grid
from wayplan.maps import decode_map
from wayplan.models import PlanRequest

FULL = ("arena", "den312d", "Berlin_0_256")
SAMPLED = ("AcrosstheCape", "maze512-1-0", "random512-10-0", "8room_000")
SAMPLE_LINES = 200
MAPS = FULL + SAMPLED

PLANNERS = {
    "astar": {
        "epsilon": 1.0,
        "heuristic": "octile",
        "connectivity": 8,
        "diagonal": "no_corner_cutting",
    },
    "dijkstra": {"connectivity": 8, "diagonal": "no_corner_cutting"},
}


class Benchmark:
    def __init__(self, directory: Path, name: str) -> None:
        self.name = name
        self.map_path = directory / f"{name}.map"
        self.traversable = read_movingai(self.map_path)
        cost = np.where(self.traversable, FREE, LETHAL).astype(np.uint8)
        self.grid = Grid(cost)
        every = read_scenarios(directory / f"{name}.map.scen")
        self.total_lines = len(every)
        self.scenarios = every if name in FULL else even_sample(every, SAMPLE_LINES)


@cache
def _benchmark(directory: Path, name: str) -> Benchmark:
    return Benchmark(directory, name)


@pytest.fixture(scope="module")
def benchmark_map(movingai_dir: Path):
    """Each map is read once per module, whichever tests use it."""

    def get(name: str) -> Benchmark:
        return _benchmark(movingai_dir, name)

    yield get
    _benchmark.cache_clear()


def check_line(bench: Benchmark, scenario: Scenario, planner: str) -> list[str]:
    """Every problem with one planner's answer to one scenario line."""
    where = f"{bench.name}.map.scen line {scenario.line} {scenario.start}->{scenario.goal}"
    out = solve(planner, bench.grid, scenario.start, scenario.goal, **PLANNERS[planner])
    problems = []
    tolerance = movingai_tolerance(scenario.optimal, scenario.width, scenario.height)
    if not abs(out.cost - scenario.optimal) <= tolerance:
        problems.append(f"{where}: cost {out.cost!r}, optimal {scenario.optimal!r}")
    for problem in naive.path_problems(
        out.cells,
        bench.traversable,
        scenario.start,
        scenario.goal,
        connectivity=8,
        diagonal="no_corner_cutting",
    ):
        problems.append(f"{where}: illegal path: {problem}")
    recomputed = naive.path_cost(out.cells, bench.grid.cost)
    if not math.isclose(recomputed, out.cost, rel_tol=1e-9, abs_tol=1e-9):
        problems.append(f"{where}: reported cost {out.cost!r} but the cells cost {recomputed!r}")
    if out.expanded < 1:
        problems.append(f"{where}: expanded {out.expanded}")
    return problems


@pytest.mark.parametrize("name", MAPS)
def test_independent_reader_agrees_with_the_decoder(benchmark_map, name: str) -> None:
    bench = benchmark_map(name)
    spec = PlanRequest.model_validate(
        {
            "map": {"kind": "movingai", "text": bench.map_path.read_bytes().decode("ascii")},
            "start": {"cell": [0, 0]},
            "goal": {"cell": [0, 0]},
        }
    ).map
    grid = decode_map(spec, max_cells=10**7)
    assert (grid.width, grid.height) == bench.traversable.shape[::-1]
    assert np.array_equal(grid.traversable(), bench.traversable)


@pytest.mark.parametrize("name", MAPS)
def test_scenario_file_matches_its_map(benchmark_map, name: str) -> None:
    bench = benchmark_map(name)
    expected = SAMPLE_LINES if name in SAMPLED else bench.total_lines
    assert len(bench.scenarios) == expected
    for s in bench.scenarios:
        assert s.map_name == f"{name}.map"
        assert (s.width, s.height) == bench.traversable.shape[::-1]
        assert bench.traversable[s.start[1], s.start[0]], s
        assert bench.traversable[s.goal[1], s.goal[0]], s


@pytest.mark.slow  # ~20 s compiled; far longer under NUMBA_DISABLE_JIT
@pytest.mark.parametrize("planner", sorted(PLANNERS))
@pytest.mark.parametrize("name", MAPS)
def test_scenarios(benchmark_map, name: str, planner: str) -> None:
    bench = benchmark_map(name)
    problems: list[str] = []
    for scenario in bench.scenarios:
        problems += check_line(bench, scenario, planner)
    assert not problems, f"{len(problems)} problem(s):\n" + "\n".join(problems[:20])


@pytest.mark.slow
def test_corner_cutting_would_change_the_answers(benchmark_map) -> None:
    """The rule matters: with diagonals always allowed, some arena lines come out shorter
    than the benchmark's optimum (SOURCE.md), so the check above does discriminate."""
    bench = benchmark_map("arena")
    shorter = 0
    for s in bench.scenarios:
        out = solve("astar", bench.grid, s.start, s.goal, diagonal="always")
        assert out.cost <= s.optimal + movingai_tolerance(s.optimal, s.width, s.height)
        shorter += out.cost < s.optimal - 1e-3
    assert shorter > 0


@pytest.mark.slow
@pytest.mark.parametrize("heuristic", ["euclidean", "chebyshev", "zero"])
@pytest.mark.parametrize("name", ["arena", "den312d"])
def test_other_admissible_heuristics_are_optimal(benchmark_map, name: str, heuristic: str) -> None:
    bench = benchmark_map(name)
    for s in bench.scenarios:
        out = solve("astar", bench.grid, s.start, s.goal, heuristic=heuristic)
        assert abs(out.cost - s.optimal) <= movingai_tolerance(s.optimal, s.width, s.height), s
        assert not naive.path_problems(out.cells, bench.traversable, s.start, s.goal), s


@pytest.mark.slow
@pytest.mark.parametrize("planner", sorted(PLANNERS))
@pytest.mark.parametrize("name", MAPS)
def test_through_the_engine(engine, benchmark_map, name: str, planner: str) -> None:
    """First, middle and last sampled line as full requests with a ``movingai`` spec."""
    bench = benchmark_map(name)
    text = bench.map_path.read_bytes().decode("ascii")  # CRLF kept for Berlin
    lines = bench.scenarios
    for s in (lines[0], lines[len(lines) // 2], lines[-1]):
        request = PlanRequest.model_validate(
            {
                "map": {"kind": "movingai", "text": text},
                "start": {"cell": list(s.start)},
                "goal": {"cell": list(s.goal)},
                "planner": planner,
                "options": PLANNERS[planner],
            }
        )
        result = engine.plan(request)
        assert result.status == PlanStatus.SUCCEEDED, (s, result.message)
        tolerance = movingai_tolerance(s.optimal, s.width, s.height)
        assert abs(result.cost - s.optimal) <= tolerance, (s, result.cost)
        cells = [tuple(c) for c in result.path.cells]
        assert not naive.path_problems(cells, bench.traversable, s.start, s.goal)
        assert result.start_cell == s.start and result.goal_cell == s.goal
        # Resolution 1 m and no cell costs: the metric length is the cost.
        assert result.length_m == pytest.approx(result.cost, rel=1e-9)
        # Cell centres at (x + 0.5, y + 0.5) m with the default origin.
        assert [(p.x, p.y) for p in result.path.poses] == [(x + 0.5, y + 0.5) for x, y in cells]
        direct = solve(planner, bench.grid, s.start, s.goal, **PLANNERS[planner])
        assert cells == [tuple(c) for c in direct.cells.tolist()]
        assert result.expanded == direct.expanded
