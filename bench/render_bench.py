"""``python -m bench.render_bench``: how long a plan's picture takes on 1000 x 1000 maps.

Plans once per map in process (A*, and grassfire with its field for the heat-map row),
then times the picture alone, median of ``--repeat`` samples:

* ``draw``: the layers onto an RGB array (map, heat map if any, path and markers);
* ``png``: encoding that array (``wayplan.render.png``: zlib-ng level 2);
* ``plan_png``: both, as ``POST /v1/plan`` with ``Accept: image/png`` and ``--png`` run it.

The target is ``plan_png`` <= 50 ms on a 1000 x 1000 map, judged on CPU time: the
development machine is shared, and its wall times mostly measure the wait for a core.
Run from the repository root with the service on the path:
``PYTHONPATH=service:clients:. python -m bench.render_bench``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from functools import partial

import numpy as np

from bench import maps
from wayplan import render
from wayplan.engine import Engine, PlanOutcome
from wayplan.models import PlanRequest
from wayplan.settings import WayplanSettings

TARGET_MS = 50.0


def _median_ms(fn: Callable[[], object], repeat: int) -> tuple[float, float]:
    """Median wall and median CPU (this thread's) milliseconds of ``fn()``. On a shared,
    loaded machine the wall time mostly measures waiting for a core; the CPU time is
    what the picture costs."""
    fn()  # first call outside the samples: imports, page faults
    wall, cpu = [], []
    for _ in range(repeat):
        started, started_cpu = time.perf_counter(), time.thread_time()
        fn()
        wall.append(time.perf_counter() - started)
        cpu.append(time.thread_time() - started_cpu)
    return statistics.median(wall) * 1e3, statistics.median(cpu) * 1e3


def _outcome(engine: Engine, bench_map: maps.BenchMap, planner: str, **options) -> PlanOutcome:
    request = PlanRequest.model_validate(
        {
            "map": {
                "kind": "occupancy_grid",
                "width": bench_map.shape[1],
                "height": bench_map.shape[0],
                "encoding": "base64",
                "data": _occupancy_base64(bench_map.cost),
            },
            "start": {"cell": list(bench_map.start)},
            "goal": {"cell": list(bench_map.goal)},
            "planner": planner,
            "options": options,
            "deadline_ms": 60_000,
        }
    )
    return engine.plan_outcome(request)


def _occupancy_base64(cost: np.ndarray) -> str:
    import base64

    occupancy = np.where(cost >= 254, 100, 0).astype(np.int8)
    return base64.b64encode(occupancy.tobytes()).decode()


def _pair(times: tuple[float, float]) -> str:
    return f"{times[0]:.1f} / {times[1]:.1f}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.render_bench", description=__doc__)
    parser.add_argument("--repeat", type=int, default=15)
    args = parser.parse_args(argv)

    engine = Engine(WayplanSettings(max_cells=25_000_000))
    cases = [
        ("random1000 astar", _outcome(engine, maps.random_map(1000), "astar")),
        ("maze1000 astar", _outcome(engine, maps.maze_map(1000), "astar")),
        (
            "maze1000 grassfire+field",
            _outcome(engine, maps.maze_map(1000), "grassfire", return_field=True),
        ),
    ]
    print(
        f"{'case':<26} {'pixels':>11} {'path':>7} {'draw ms':>13} {'png ms':>13} "
        f"{'plan_png ms':>13} {'png KB':>7}  (wall / cpu; target cpu <= {TARGET_MS:g} ms)"
    )
    worst = 0.0
    for name, outcome in cases:
        grid = outcome.grid
        layers = render.plan_layers(outcome)
        rgb = render.render(grid, layers)
        draw = _median_ms(partial(render.render, grid, layers), args.repeat)
        png = _median_ms(partial(render.encode_png, rgb), args.repeat)
        total = _median_ms(partial(render.plan_png, outcome), args.repeat)
        worst = max(worst, total[1])
        size = len(render.plan_png(outcome)) / 1024
        output = outcome.output
        path = 0 if output is None or output.cells is None else len(output.cells)
        print(
            f"{name:<26} {rgb.shape[1]:>5}x{rgb.shape[0]:<5} {path:>7} {_pair(draw):>13} "
            f"{_pair(png):>13} {_pair(total):>13} {size:>7.0f}  "
            f"{'PASS' if total[1] <= TARGET_MS else 'MISS'}"
        )
    print(f"medians of {args.repeat} samples; the slowest plan_png: {worst:.1f} ms of cpu")
    return 0 if worst <= TARGET_MS else 1


if __name__ == "__main__":
    raise SystemExit(main())
