"""The benchmark code runs: its tables render, one tiny case of each group goes through
the same code as a real run, and a failing row is reported rather than raised. No
timing is asserted (performance is measured in bench/, not here)."""

from __future__ import annotations

import asyncio
import http.client
import importlib
import json

import numpy as np
import pytest

from bench import maps
from bench.__main__ import GROUPS
from bench.e2e_bench import EndToEnd, check_reply, long_path_rows, reply_outcome, rows_table
from bench.http_bench import post_plan
from bench.http_stream_bench import robot_streams
from bench.planner_rows import MapRun, map_table
from bench.planners import Case, make_problem, planner_call
from bench.tables import Column, Report, Table, render_markdown, render_text
from bench.targets import ratio_target, targets_table
from bench.timing import Settings
from wayplan.engine import Engine
from wayplan.server import BackgroundServer
from wayplan.settings import WayplanSettings

TINY = Settings(repeat=1, budget_s=0.1, min_sample_s=0.001)


def quiet(_: str) -> None:
    pass


def test_one_table_renders_for_the_terminal_and_as_markdown() -> None:
    table = Table(
        [Column("solver"), Column("ms", right=True), Column("note", markdown=False)],
        title="demo",
    )
    table.add("astar", "1.50", "a | note", bold=True)
    table.add("pyastar2d", "12.25", "")
    text = render_text(table)
    markdown = render_markdown(table)

    lines = text.splitlines()
    assert lines[0] == "demo"
    header, rule, ours, peer = lines[2:]
    assert ours.startswith("* astar") and peer.startswith("  pyastar2d")
    # The right-aligned column ends at the same place on every line.
    end = header.index("ms") + 2
    assert ours[:end].endswith("1.50") and peer[:end].endswith("12.25")
    assert len(rule.split()) == 3

    assert "| solver | ms |" in markdown and "|---|--:|" in markdown
    assert "| **astar** | 1.50 |" in markdown and "| pyastar2d | 12.25 |" in markdown
    assert "note" not in markdown  # a terminal-only column

    report = Report()
    report.text("terminal only", markdown=False)
    report.table(table)
    assert "terminal only" in report.render_text() and text in report.render_text()
    assert "terminal only" not in report.render_markdown()
    assert markdown in report.render_markdown()


def test_every_group_module_has_a_main() -> None:
    for module in GROUPS.values():
        assert callable(importlib.import_module(module).main)


def test_serpentine_map_needs_the_whole_width_between_walls() -> None:
    bm = maps.serpentine_map(24)
    assert bm.cost[2, :-2].all() and not bm.cost[2, -2:].any()  # first wall open on the right
    assert bm.cost[6, 2:].all() and not bm.cost[6, :2].any()  # the next on the left
    case = planner_call("astar", make_problem(bm.cost, bm.start, bm.goal))
    out = case.finish(case.run())
    assert len(out.cells) > 5 * 24  # six walls, each crossed after running the width


def test_a_tiny_planner_map_runs_through_the_checks() -> None:
    run = MapRun(maps.maze_map(21), TINY, quiet)
    run.run_ours()
    run.run_floor()
    run.time_rows()
    assert run.mismatches == []
    assert all(r.times for r in run.rows)
    table = map_table(run)
    assert {row[0] for row in table.rows} >= {"astar", "dijkstra", "grassfire", "floor BFS"}
    target = ratio_target(
        "grassfire <= 9x floor",
        "maze21",
        9.0,
        run,
        ("grassfire sweep", "always"),
        ("floor BFS", "always"),
    )
    assert target.ratio is not None and target.verdict.startswith(("PASS", "MISS"))
    render_text(targets_table([target]))


def test_a_tiny_long_path_case_in_process_agrees_with_the_planner() -> None:
    engine = Engine(WayplanSettings(zenoh_enabled=False))
    run = long_path_rows(maps.serpentine_map(24), engine, None, None, TINY)
    assert run.mismatches == []
    engine_row = run.row(("engine.plan", "-"))
    assert engine_row.times and any("cost = planner call ✓" in n for n in engine_row.note)
    assert len(rows_table(run).rows) == len(run.rows)


def test_an_http_reply_is_checked_and_a_rejected_request_is_an_error_row() -> None:
    bm = maps.serpentine_map(24)
    problem = make_problem(bm.cost, bm.start, bm.goal)
    path = planner_call("astar", problem)
    with BackgroundServer(WayplanSettings(zenoh_enabled=False, workers=1)) as server:
        port = int(server.url.rsplit(":", 1)[1])

        def http_case(body: dict) -> Case:
            def run() -> bytes:
                connection = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
                try:
                    return post_plan(connection, json.dumps(body).encode())
                finally:
                    connection.close()

            return Case(run, reply_outcome)

        run = EndToEnd(bm.name, bm.description, TINY, quiet)
        run.add("astar planner call", "-", path, ours=True)
        run.add("http", "json", http_case(maps.plan_request(bm)), ours=True, may_fail=True)
        bogus = http_case(maps.plan_request(bm, no_such_field=1))
        run.add("http", "bogus", bogus, ours=True, may_fail=True)
        check_reply(run, ("http", "json"))
        run.time_rows()

    ok, rejected = run.row(("http", "json")), run.row(("http", "bogus"))
    cells = path.finish(path.run()).cells
    assert any(f"{len(cells):,} poses, cost = planner call ✓" in n for n in ok.note)
    assert ok.times and not ok.error
    assert rejected.error is not None and "HTTP 422" in rejected.error and not rejected.times
    assert run.mismatches == []
    target = ratio_target("http", bm.name, 3.0, run, ("http", "bogus"), ("http", "json"))
    assert target.verdict.startswith("ERROR") and "422" in target.verdict
    assert "ERROR" in render_text(rows_table(run, ("astar planner call", "-")))


@pytest.mark.parametrize("encoding", ["json", "base64"])
def test_occupancy_spec_round_trips_through_the_service_decoder(encoding: str) -> None:
    from wayplan import maps as service_maps
    from wayplan.models import PlanRequest

    bm = maps.random_occupancy(17, seed=3)
    request = PlanRequest.model_validate(maps.plan_request(bm, map_encoding=encoding))
    grid = service_maps.decode_map(request.map, max_cells=10_000)
    np.testing.assert_array_equal(grid.cost != 0, bm.cost != 0)


def test_the_step_group_times_real_ticks_in_process_and_over_http(engine: Engine) -> None:
    from bench import step_bench
    from bench.transport import Case, measure

    ticks = step_bench.Ticks(maps.open_map(64).cost, 5)
    case = Case("tiny", b"", {1: 6})
    settings = WayplanSettings(zenoh_enabled=False, workers=1, step_workers=1)
    with BackgroundServer(settings) as server:
        port = int(server.url.rsplit(":", 1)[1])
        rows = [
            measure(case, "in-process step", 1, step_bench.in_process(engine, ticks)),
            measure(case, "in-process + codec", 1, step_bench.in_process_codec(engine, ticks)),
            measure(case, "http", 1, step_bench.over_http(port, ticks)),
            measure(case, "tick: ray-cast only", 1, step_bench.tick(ticks, None)),
        ]
    assert [row.requests for row in rows] == [6] * 4
    http_row = next(row for row in rows if row.mode == "http")
    overhead = {"http": {"overhead_ms": 1.0, "overhead_min_ms": 0.5}}
    (target,) = step_bench.targets([http_row], overhead)
    assert target.verdict.startswith("PASS")
    assert len(ticks.decoded[0].scan.ranges) == step_bench.BEAMS


def test_the_stream_group_runs_a_few_robots_against_a_child_replica() -> None:
    from bench import stream_bench
    from bench.tables import render_text
    from bench.targets import targets_table

    report = {
        "cpus": 2,
        "load_average_start": (0.0, 0.0, 0.0),
        "load_average_end": (0.0, 0.0, 0.0),
        "commands": stream_bench.commands_cost(1, size=200),
        "streams": stream_bench.streams(robots=3, processes=1, path_m=1.0, probes=2),
    }
    assert report["commands"]["status"] == "SUCCEEDED" and report["commands"]["commands"] > 0
    streams = report["streams"]
    assert streams["statuses"] == {"SUCCEEDED": 3}
    assert streams["commands_received"] == streams["commands_sent"] > 3 * 20
    assert streams["intervals"] == streams["commands_received"] - 3
    assert streams["service_lateness"]["fired"] > 0  # one firing may send several commands
    assert len(stream_bench.targets(report)) == 2
    render_text(targets_table(stream_bench.targets(report)))
    stream_bench.print_report(report)


def test_a_few_realtime_streams_go_through_the_http_stream_bench() -> None:
    with BackgroundServer(WayplanSettings(zenoh_enabled=False, workers=1)) as server:
        intervals = asyncio.run(robot_streams(server.url, 2, 50.0, 0.3))
    assert len(intervals) >= 4 and all(interval > 0 for _, interval in intervals)


def test_the_startup_group_plans_on_the_map_server_files_it_writes(tmp_path) -> None:
    """The map it writes is the benchmark map (read back through the service's own map
    file loader), and one timed run of the CLI on a small one goes through."""
    from bench.startup_bench import main, write_map_server
    from wayplan.maps import decode_map, load_map_file

    bench_map = maps.random_map(40)
    grid = decode_map(load_map_file(write_map_server(tmp_path, bench_map)), max_cells=10**6)
    np.testing.assert_array_equal(grid.cost, bench_map.cost)
    assert main(["--repeat", "1", "--size", "40"]) in (0, 1)  # a timing, not asserted
