"""The ``wayplan`` command as a user runs it: ``python -m wayplan`` in a subprocess, on a
map_server YAML, a Moving AI ``.map`` and JSON map files; exit codes 0 (a path), 1
(planning failed: the status says why) and 2 (the request could not be run)."""

from __future__ import annotations

import base64
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from reference import naive
from reference.support import Nav2Map, read_movingai, read_scenarios

from wayplan import __version__ as wayplan_version
from wayplan.errors import PlanStatus
from wayplan.models import PlanResult
from wayplan.planners import registry

REPO = Path(__file__).resolve().parents[1]


def wayplan(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    paths = [str(REPO / "service"), str(REPO / "clients")]
    env["PYTHONPATH"] = os.pathsep.join(
        [*paths, env["PYTHONPATH"]] if env.get("PYTHONPATH") else paths
    )
    return subprocess.run(
        [sys.executable, "-m", "wayplan", *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=timeout,
        cwd=REPO,
        check=False,
    )


def no_traceback(proc: subprocess.CompletedProcess) -> None:
    assert "Traceback" not in proc.stderr and "Traceback" not in proc.stdout, proc.stderr


@pytest.mark.parametrize(
    "command",
    [["planners"], ["plan", "--map", "builtin:demo", "--start", "0.5,0.5", "--goal", "9,1"]],
)
def test_a_reader_that_goes_away_ends_the_command_quietly(command: list[str]) -> None:
    """``wayplan planners | head -1``: the pipe closes before the listing is written (a
    plan's summary fits stdout's buffer: its flush at the end meets the closed pipe)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO / "service")])}
    env.pop("PYTHONUNBUFFERED", None)  # buffered, as a pipe is by default
    read, write = os.pipe()
    os.close(read)  # nobody will ever read: the first write raises EPIPE
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "wayplan", *command],
            stdout=write,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
            timeout=120,
            check=False,
        )
    finally:
        os.close(write)
    assert proc.returncode == 141
    assert "Traceback" not in proc.stderr and "Exception ignored" not in proc.stderr, proc.stderr


def test_planners_lists_the_registry() -> None:
    proc = wayplan("planners")
    assert proc.returncode == 0, proc.stderr
    no_traceback(proc)
    for spec in registry.all_planners():
        assert spec.name in proc.stdout
        assert spec.description in proc.stdout
        for option, field in spec.options.model_fields.items():
            assert f"--option {option}=" in proc.stdout
            if isinstance(field.default, (int, float)) and not isinstance(field.default, bool):
                assert f"{option}={field.default}" in proc.stdout
    assert "no_corner_cutting" in proc.stdout and "octile" in proc.stdout


def test_plan_on_a_map_server_yaml_with_world_points(rosmaps_dir: Path) -> None:
    """tb3_sandbox's origin is (-10, -10), so the coordinates are negative."""
    tb3 = Nav2Map(rosmaps_dir / "tb3_sandbox.yaml")
    start_cell, goal_cell = tb3.far_apart_free_cells()
    start, goal = tb3.world(start_cell), tb3.world(goal_cell)
    assert start[0] < 0 and start[1] < 0
    proc = wayplan(
        "plan",
        "--map",
        str(rosmaps_dir / "tb3_sandbox.yaml"),
        "--start",
        f"{start[0]},{start[1]}",
        "--goal",
        f"{goal[0]},{goal[1]}",
        "--planner",
        "astar",
        "--json",
    )
    assert proc.returncode == 0, proc.stderr
    result = PlanResult.model_validate_json(proc.stdout)
    assert result.status == PlanStatus.SUCCEEDED and result.planner == "astar"
    assert result.start_cell == start_cell and result.goal_cell == goal_cell
    cells = [tuple(c) for c in result.path.cells]
    assert not naive.path_problems(cells, tb3.free, start_cell, goal_cell)
    first = result.path.poses[0]
    assert abs(first.x - start[0]) <= tb3.resolution / 2
    assert abs(first.y - start[1]) <= tb3.resolution / 2


def test_plan_readable_summary(rosmaps_dir: Path) -> None:
    tb3 = Nav2Map(rosmaps_dir / "tb3_sandbox.yaml")
    start_cell, goal_cell = tb3.far_apart_free_cells()
    proc = wayplan(
        "plan",
        "--map",
        str(rosmaps_dir / "tb3_sandbox.yaml"),
        "--start-cell",
        "{},{}".format(*start_cell),
        "--goal-cell",
        "{},{}".format(*goal_cell),
        "--planner",
        "grassfire",
    )
    assert proc.returncode == 0, proc.stderr
    lines = dict(line.split(":", 1) for line in proc.stdout.splitlines() if ":" in line)
    assert lines["status"].strip() == "SUCCEEDED"
    assert float(lines["cost"]) > 0 and int(lines["poses"].split()[0]) > 1
    assert lines["length"].strip().endswith("m")
    assert int(lines["expanded"]) > 0


@pytest.mark.parametrize("planner", ["astar", "dijkstra"])
def test_plan_on_a_movingai_map(movingai_dir: Path, planner: str) -> None:
    scenario = read_scenarios(movingai_dir / "Berlin_0_256.map.scen")[-1]  # CRLF map
    proc = wayplan(
        "plan",
        "--map",
        str(movingai_dir / "Berlin_0_256.map"),
        "--start-cell",
        "{},{}".format(*scenario.start),
        "--goal-cell",
        "{},{}".format(*scenario.goal),
        "--planner",
        planner,
        "--option",
        "diagonal=no_corner_cutting",
        "--option",
        "connectivity=8",
        "--json",
    )
    assert proc.returncode == 0, proc.stderr
    result = PlanResult.model_validate_json(proc.stdout)
    assert result.cost == pytest.approx(scenario.optimal, rel=1e-5)
    free = read_movingai(movingai_dir / "Berlin_0_256.map")
    assert not naive.path_problems(
        [tuple(c) for c in result.path.cells], free, scenario.start, scenario.goal
    )


def occupancy_cost() -> np.ndarray:
    data = np.zeros((6, 9), dtype=int)
    data[0:5, 4] = 100  # a wall with a gap at the top row
    data[2, 7] = -1
    return data


def test_plan_on_an_occupancy_grid_json_spec(tmp_path: Path) -> None:
    data = occupancy_cost()
    path = tmp_path / "grid.json"
    path.write_text(
        json.dumps(
            {
                "kind": "occupancy_grid",
                "width": 9,
                "height": 6,
                "resolution": 0.5,
                "origin": {"x": 1.0, "y": 2.0},
                "data": data.ravel().tolist(),
            }
        )
    )
    proc = wayplan(
        "plan",
        "--map",
        str(path),
        "--start",
        "1.25,2.25",
        "--goal",
        "5.25,2.25",
        "--option",
        "connectivity=4",
        "--option",
        "heuristic=manhattan",
        "--json",
    )
    assert proc.returncode == 0, proc.stderr
    result = PlanResult.model_validate_json(proc.stdout)
    assert result.start_cell == (0, 0) and result.goal_cell == (8, 0)
    # Up the left side to the gap in row 5, across, and down: 5 + 8 + 5 steps.
    assert result.cost == pytest.approx(18.0)
    assert all(
        abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1
        for a, b in zip(result.path.cells, result.path.cells[1:], strict=False)
    )


def test_plan_on_a_ros_occupancy_grid_message_dump(tmp_path: Path) -> None:
    data = occupancy_cost()
    path = tmp_path / "msg.json"
    path.write_text(
        json.dumps(
            {
                "header": {"frame_id": "map"},
                "info": {
                    "width": 9,
                    "height": 6,
                    "resolution": 1.0,
                    "origin": {
                        "position": {"x": 0.0, "y": 0.0, "z": 0.0},
                        "orientation": {"x": 0, "y": 0, "z": 0, "w": 1},
                    },
                },
                "data": data.ravel().tolist(),
            }
        )
    )
    proc = wayplan(
        "plan", "--map", str(path), "--start-cell", "0,0", "--goal-cell", "7,2", "--json"
    )
    assert proc.returncode == 1, proc.stderr  # (7, 2) is unknown: planning fails
    assert PlanResult.model_validate_json(proc.stdout).status == PlanStatus.GOAL_OCCUPIED
    proc = wayplan(
        "plan",
        "--map",
        str(path),
        "--start-cell",
        "0,0",
        "--goal-cell",
        "7,2",
        "--allow-unknown",
        "--json",
    )
    assert proc.returncode == 0, proc.stderr
    assert PlanResult.model_validate_json(proc.stdout).path.cells[-1] == (7, 2)


def test_planning_failure_exits_1(tmp_path: Path) -> None:
    path = tmp_path / "walled.json"
    data = np.zeros((5, 5), dtype=int)
    data[:, 2] = 100
    path.write_text(
        json.dumps(
            {
                "kind": "occupancy_grid",
                "width": 5,
                "height": 5,
                "resolution": 1.0,
                "data": data.ravel().tolist(),
            }
        )
    )
    proc = wayplan(
        "plan",
        "--map",
        str(path),
        "--start-cell",
        "0,0",
        "--goal-cell",
        "4,4",
        "--planner",
        "dijkstra",
    )
    assert proc.returncode == 1
    no_traceback(proc)
    assert "NO_VALID_PATH" in proc.stdout


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--planner", "rrt_star"], "INVALID_PLANNER"),
        (["--option", "no_such_option=1"], "INVALID_REQUEST"),
        (["--option", "heuristic=manhattan"], "manhattan"),
        (["--option", "epsilon=0.5"], "epsilon"),
    ],
)
def test_request_errors_exit_2(movingai_dir: Path, args: list[str], expected: str) -> None:
    proc = wayplan(
        "plan",
        "--map",
        str(movingai_dir / "arena.map"),
        "--start-cell",
        "1,1",
        "--goal-cell",
        "5,5",
        *args,
    )
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    no_traceback(proc)
    assert expected in proc.stderr


def test_missing_map_file_is_a_clear_error(tmp_path: Path) -> None:
    proc = wayplan(
        "plan", "--map", str(tmp_path / "nowhere.yaml"), "--start-cell", "0,0", "--goal-cell", "1,1"
    )
    assert proc.returncode == 2
    no_traceback(proc)
    assert "nowhere.yaml" in proc.stderr


def test_a_planner_given_a_map_kind_it_does_not_accept_is_a_clear_error(tmp_path: Path) -> None:
    """The warm-up before the clock skips what the planner cannot run; the plan says why."""
    path = tmp_path / "graph.json"
    edges = [{"from": 1, "to": 2, "cost": 1.0}]
    path.write_text(json.dumps({"kind": "graph", "nodes": [{"id": 1}, {"id": 2}], "edges": edges}))
    cells = ("--start-cell", "0,0", "--goal-cell", "1,1")
    proc = wayplan("plan", "--map", str(path), *cells, "--planner", "grassfire")
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    no_traceback(proc)
    assert "does not accept graph maps" in proc.stderr


def test_usage_errors_exit_2(movingai_dir: Path) -> None:
    proc = wayplan(
        "plan", "--map", str(movingai_dir / "arena.map"), "--start-cell", "1", "--goal-cell", "5,5"
    )
    assert proc.returncode == 2  # argparse's own usage error
    assert "X,Y" in proc.stderr


@pytest.mark.parametrize(
    "points",
    [["--goal-cell", "5,5"], ["--start", "1,1", "--start-cell", "1,1", "--goal-cell", "5,5"]],
)
def test_start_must_be_given_exactly_once(movingai_dir: Path, points: list[str]) -> None:
    proc = wayplan("plan", "--map", str(movingai_dir / "arena.map"), *points)
    no_traceback(proc)
    assert "--start" in proc.stderr
    assert proc.returncode == 2


# ------------------------------------------------------------ first contact


def test_version() -> None:
    proc = wayplan("--version")
    assert proc.returncode == 0 and proc.stdout.strip() == f"wayplan {wayplan_version}"


def test_builtin_map_goal_yaw_and_budget() -> None:
    base = ["plan", "--map", "builtin:demo", "--start", "0.5,0.5", "--json"]
    proc = wayplan(*base, "--goal", "9,1,1.25")
    assert proc.returncode == 0, proc.stderr
    result = PlanResult.model_validate_json(proc.stdout)
    assert result.path.poses[-1].yaw == 1.25  # the goal's heading, as given
    starved = wayplan(*base, "--goal", "9,1", "--max-expansions", "5")
    assert starved.returncode == 1
    timed_out = PlanResult.model_validate_json(starved.stdout)
    assert timed_out.status == PlanStatus.TIMEOUT and timed_out.expanded <= 5
    unknown = wayplan("plan", "--map", "builtin:nope", "--start-cell", "1,1", "--goal-cell", "2,2")
    assert unknown.returncode == 2 and "valid names: demo, maze" in unknown.stderr
    no_traceback(unknown)


@pytest.mark.parametrize(("scale", "cost"), [("0", 4.0), ("1", 6.0), ("3", 10.0)])
def test_cost_scale_weighs_cell_costs(tmp_path: Path, scale: str, cost: float) -> None:
    path = tmp_path / "corridor.json"
    # One row of occupancy 50 (cost 126 of 252): a step costs 1 + scale * 0.5.
    path.write_text(
        json.dumps({"kind": "occupancy_grid", "width": 5, "height": 1, "data": [50] * 5})
    )
    proc = wayplan(
        "plan", "--map", str(path), "--start-cell", "0,0", "--goal-cell", "4,0",
        "--cost-scale", scale, "--json",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert PlanResult.model_validate_json(proc.stdout).cost == pytest.approx(cost)


def _turns(cells: list) -> list[int]:
    """Where the direction of a cell path changes, plainly."""
    return [
        i
        for i in range(1, len(cells) - 1)
        if (cells[i][0] - cells[i - 1][0], cells[i][1] - cells[i - 1][1])
        != (cells[i + 1][0] - cells[i][0], cells[i + 1][1] - cells[i][1])
    ]


def test_summary_shows_the_path(movingai_dir: Path) -> None:
    args = ["plan", "--map", "builtin:maze", "--start-cell", "1,1", "--goal-cell", "99,99"]
    text, as_json = wayplan(*args), wayplan(*args, "--json")
    assert text.returncode == 0, text.stderr
    result = PlanResult.model_validate_json(as_json.stdout)
    turns = _turns([list(c) for c in result.path.cells])
    lines = text.stdout.splitlines()
    assert f"poses:    {len(result.path.poses)} ({len(turns)} turning points)" in lines
    rows = [line.split() for line in lines if line.startswith("  ")]
    labels = [row[0] for row in rows if row[0] in ("first", "turn", "last")]
    assert labels == ["first"] + ["turn"] * min(len(turns), 10) + ["last"]
    shown = [int(row[1]) for row in rows if row[0] in ("first", "turn", "last")]
    assert shown == [0, *turns[:10], len(result.path.poses) - 1]
    for row in rows:
        if row[0] in ("first", "turn", "last"):
            pose = result.path.poses[int(row[1])]
            assert float(row[3]) == pytest.approx(pose.x, abs=5e-4)
            assert float(row[5]) == pytest.approx(pose.y, abs=5e-4)
    assert len(turns) > 10 and f"... {len(turns) - 10} more turning points" in text.stdout


def test_planning_time_excludes_kernel_loading() -> None:
    """In a fresh process, the plan the CLI times loads no kernel: the warm-up did."""
    program = """
import json
from wayplan.engine import Engine
from wayplan.models import PlanRequest
from wayplan.settings import WayplanSettings

def loads(engine):
    return sum(k.loaded_from_cache + k.compiled for k in engine.kernel_states())

engine = Engine(WayplanSettings())
request = PlanRequest.model_validate({"map": {"kind": "builtin", "name": "maze"},
    "start": {"cell": [1, 1]}, "goal": {"cell": [99, 99]}, "planner": "dijkstra"})
before = loads(engine)
engine.warm_up_for(request)
warmed = loads(engine)
result = engine.plan(request)
print(json.dumps([before, warmed, loads(engine), result.status]))
"""
    proc = run_python(program)
    before, warmed, after, status = json.loads(proc.stdout)
    assert status == "SUCCEEDED"
    assert before == 0 and warmed > 0  # a fresh process, then the planner's kernels
    assert after == warmed  # the timed plan loaded nothing more


# A request's kernels: (module.kernel -> signatures loaded or compiled) after the warm-up
# and after the plan, in a fresh process; "cold" plans without warming up first.
KERNEL_LOADS = r"""
import base64, json, sys
from wayplan.engine import Engine
from wayplan.models import PlanRequest
from wayplan.settings import WayplanSettings

def loads(engine):
    return {f"{k.module}.{k.kernel}": k.loaded_from_cache + k.compiled
            for k in engine.kernel_states() if k.loaded_from_cache + k.compiled}

engine = Engine(WayplanSettings())
raw, mode = json.loads(sys.argv[1]), sys.argv[2]
if raw["map"] == "pgm":  # a map_server map, as the CLI sends a YAML and its PGM
    walls = ((3, 3), (3, 4), (4, 3))
    pixels = bytes(0 if (x, y) in walls else 254 for y in range(8) for x in range(8))
    image = base64.b64encode(b"P5 8 8 255\n" + pixels).decode()
    raw["map"] = {"kind": "map_server", "yaml": "image: m.pgm\nresolution: 0.05\n"
                  "origin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.25\n",
                  "image": image}
request = PlanRequest.model_validate(raw)
if mode == "warm":
    engine.warm_up_for(request)
warmed = loads(engine)
result = engine.plan(request)
print(json.dumps([warmed, loads(engine), result.status]))
"""


WARM_UP_CASES = {
    "pgm": {"map": "pgm", "start": {"cell": [0, 0]}, "goal": {"cell": [7, 7]}},
    "pgm-radius-smoothed": {
        "map": "pgm",
        "start": {"x": 0.02, "y": 0.02},
        "goal": {"x": 0.37, "y": 0.37, "yaw": 1.0},
        "planner": "dijkstra",
        "robot": {"radius": 0.05},
        "smoothing": "shortcut",
        "path_encoding": "base64",
    },
    "grassfire-resampled": {
        "map": {"kind": "costmap", "width": 8, "height": 8, "data": [0] * 64},
        "start": {"cell": [0, 0]},
        "goal": {"cell": [7, 5]},
        "planner": "grassfire",
        "max_segment_m": 0.1,
        "path_format": "nav_msgs",
    },
    "graph-base64-no-positions": {
        "map": {
            "kind": "graph",
            "nodes": {"id": base64.b64encode(np.arange(3, dtype="<i8").tobytes()).decode()},
            "edges": {"from": [0, 1], "to": [1, 2], "cost": [1.0, 2.0]},
        },
        "start": {"node": 0},
        "goal": {"node": 2},
    },
    "graph-rows-positions": {
        "map": {
            "kind": "graph",
            "nodes": [{"id": "a", "x": 0.0, "y": 0.0}, {"id": "b", "x": 1.0, "y": 0.0}],
            "edges": [{"from": "a", "to": "b", "cost": 1.0}],
        },
        "start": {"node": "a"},
        "goal": {"node": "b"},
    },
    "body-disc": {
        "map": {"kind": "costmap", "width": 20, "height": 20, "data": [0] * 400},
        "start": {"cell": [2, 2]},
        "goal": {"cell": [17, 17]},
        "planner": "multipoint_potential_field",
        "robot": {"radius": 0.1},
    },
}
# The potential field's descent on the tiny problem meets its obstacle and runs the
# reachability wavefront, which a descent across this free map never needs.
DATA_DEPENDENT = {"body-disc"}


@pytest.mark.parametrize("case", WARM_UP_CASES)
def test_the_warm_up_loads_the_kernels_of_the_plan_and_no_others(case: str) -> None:
    """After ``warm_up_for`` the plan loads no kernel, and the warm-up loaded just what
    the same plan loads in a process that did not warm up (one whose kernels do not
    depend on the map: at least those)."""
    request = json.dumps(WARM_UP_CASES[case])
    # Once to fill the numba cache: compiling a kernel also compiles the kernels it
    # calls (and counts them), loading it from the cache does not.
    run_python(KERNEL_LOADS, request, "cold")
    warmed, after, status = json.loads(run_python(KERNEL_LOADS, request, "warm").stdout)
    _, cold, cold_status = json.loads(run_python(KERNEL_LOADS, request, "cold").stdout)
    assert status == cold_status == "SUCCEEDED"
    assert after == warmed  # the timed plan loaded nothing more
    if case in DATA_DEPENDENT:
        assert cold.items() <= warmed.items()
    else:
        assert warmed == cold  # and the warm-up nothing the plan does not use


def test_plan_imports_neither_the_web_nor_the_zenoh_stack() -> None:
    program = """
import json, sys
from wayplan.cli import main
code = main(["plan", "--map", "builtin:demo", "--start", "0.5,0.5", "--goal", "9,1"])
heavy = ("fastapi", "fastapi_offline", "starlette", "uvicorn", "zenoh", "httpx",
         "scipy.sparse", "scipy.ndimage")
loaded = sorted(m for m in sys.modules if m.split(".")[0] in heavy or m in heavy)
print(json.dumps([code, loaded]))
"""
    code, loaded = json.loads(run_python(program).stdout.splitlines()[-1])
    assert code == 0 and loaded == []


def test_an_astar_plan_imports_no_other_planner_nor_the_online_or_drawing_code() -> None:
    """Start-up: the plan loads its own planner's module and kernels only; the avoiders,
    the potential fields, the path follower (no commands asked for), the renderer and
    Pillow (no PNG map, no --png) stay out."""
    program = """
import json, sys
from wayplan.cli import main
code = main(["plan", "--map", "builtin:demo", "--start", "0.5,0.5", "--goal", "9,1"])
print(json.dumps([code, sorted(sys.modules)]))
"""
    code, modules = json.loads(run_python(program).stdout.splitlines()[-1])
    unwanted = (
        "wayplan.planners.bug",
        "wayplan.planners.dfs",
        "wayplan.planners.grassfire",
        "wayplan.planners.potential_field",
        "wayplan.planners.multipoint_potential_field",
        "wayplan.avoiders.bug",
        "wayplan.avoiders.tangent_bug",
        "wayplan.avoiders.potential_field",
        "wayplan.fields",
        "wayplan.follower",
        "wayplan.kernels.follow",
        "wayplan.kernels.bug",
        "wayplan.kernels.potential",
        "wayplan.render",
        "PIL",
    )
    assert code == 0
    assert [m for m in modules if m.startswith(unwanted)] == []


def test_a_plan_builds_only_the_wire_models_it_uses() -> None:
    """Start-up: the wire models' validators are built on first use; a service's warm-up
    (``build_all``) builds every one."""
    program = """
import json
from wayplan.cli import main
from wayplan.models import build_all, wire_models
code = main(["plan", "--map", "builtin:demo", "--start", "0.5,0.5", "--goal", "9,1"])
unbuilt = sorted(m.__name__ for m in wire_models() if not m.__pydantic_complete__)
build_all()
left = [m.__name__ for m in wire_models() if not m.__pydantic_complete__]
print(json.dumps([code, unbuilt, left]))
"""
    code, unbuilt, left = json.loads(run_python(program).stdout.splitlines()[-1])
    assert code == 0
    assert {"StepRequest", "StepResult", "ValidatePathRequest", "ErrorReply"} <= set(unbuilt)
    assert not {"PlanRequest", "PlanResult"} & set(unbuilt)
    assert left == []


# main(ARGS) with its output captured, and which of numba's compiler modules it imported:
# numba.misc.cffiimpl is imported by the refresh of numba's compiler context alone;
# numba.np.arraymath by it too (with scipy.linalg, for its BLAS check), or by a cached
# kernel that uses one of its functions.
PLAN_IN_A_PROCESS = """
import contextlib, io, json, sys
from wayplan.cli import main
out = io.StringIO()
with contextlib.redirect_stdout(out):
    code = main(sys.argv[1:])
compiler = {"numba.misc.cffiimpl", "numba.np.arraymath", "scipy.linalg"} & set(sys.modules)
print(json.dumps([code, sorted(compiler), out.getvalue()]))
"""

DEMO = ["--map", "builtin:demo", "--start", "0.5,0.5", "--goal", "9,1"]


def test_a_plan_loads_its_kernels_without_numbas_compiler_and_compiling_still_works() -> None:
    """Start-up: with the kernels in the numba cache (the first run fills it), a plan
    loads them without numba's compiler context (``wayplan.startup``), so neither its
    implementations nor scipy.linalg are imported; after the plan, compiling works as
    always, BLAS calls included."""
    program = (
        PLAN_IN_A_PROCESS
        + """
import numba
import numpy as np
a = np.arange(12.0).reshape(3, 4)
product = numba.njit(lambda x, y: x @ y)(a, a.T)
print(json.dumps(product.tolist()))
"""
    )
    run_python(program, "plan", *DEMO)
    lines = run_python(program, "plan", *DEMO).stdout.splitlines()
    code, compiler, _ = json.loads(lines[-2])
    a = np.arange(12.0).reshape(3, 4)
    assert code == 0 and compiler == []
    assert np.array_equal(json.loads(lines[-1]), a @ a.T)


# What a plan's result says, less its timing.
SAME_FIELDS = ("status", "planner", "path", "cost", "length_m", "expanded", "message")


@pytest.mark.parametrize("planner", sorted(spec.name for spec in registry.all_planners()))
def test_every_planner_plans_from_the_cli_as_in_process(planner: str) -> None:
    """The CLI's kernels, loaded without numba's compiler context, compute what the same
    kernels compute in a process that loaded it (this one)."""
    from wayplan.engine import Engine
    from wayplan.models import PlanRequest
    from wayplan.settings import WayplanSettings

    request = {
        "map": {"kind": "builtin", "name": "demo"},
        "start": {"x": 0.5, "y": 0.5},
        "goal": {"x": 9.0, "y": 1.0},
        "planner": planner,
    }
    engine = Engine(WayplanSettings())
    engine.warm_up_for(PlanRequest.model_validate(request))  # fills the numba cache
    here = engine.plan(PlanRequest.model_validate(request)).model_dump(mode="json")
    args = ["plan", *DEMO, "--planner", planner, "--json"]
    code, compiler, out = json.loads(run_python(PLAN_IN_A_PROCESS, *args).stdout)
    there = json.loads(out)
    assert "numba.misc.cffiimpl" not in compiler
    assert code == (0 if here["status"] == "SUCCEEDED" else 1)
    assert {k: there[k] for k in SAME_FIELDS} == {k: here[k] for k in SAME_FIELDS}


def run_python(program: str, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO / "service")])}
    proc = subprocess.run(
        [sys.executable, "-c", program, *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    return proc
