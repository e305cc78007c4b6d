"""End to end (``python -m bench e2e``): a whole plan as a client sees it, over HTTP,
Zenoh and the command line, against the same search in process, in one run.

    python -m bench e2e [--quick] [--repeat N] [--only NAME[,NAME]] [--json OUT]
                        [--markdown OUT] [--no-zenoh] [--no-cli]

One ``wayplan serve`` child process (its own GIL) serves HTTP on 127.0.0.1 and a
free port and Zenoh on a free loopback endpoint (multicast scouting off). Groups:

* the long-path maps (serpentine1000, maze1000): pyastar2d in process (the
  reference), our planner call and ``Engine.plan`` in process, then the round trip
  to the last byte of the reply over HTTP (a kept-alive connection, and a new one per
  call) and over Zenoh, each with the default JSON reply and with
  ``path_encoding: base64``, and ``wayplan plan --json`` as a
  subprocess (wall time: interpreter start, imports, kernel cache, plan, output);
* random1000: the engine's own ``planning_time_ms - decode_ms`` against the planner
  call alone;
* a 200,000-node chain graph in both graph forms (base64 columns, rows): in
  process, over HTTP (both encodings), and ``/healthz`` probed every 10 ms, first
  with the server idle and then while four of these plans run at once.

Every reply is checked (status, pose count and cost against our planner call); a
failed row (e.g. a 422 from a server that does not know ``path_encoding`` yet) is
reported as an error and its target as ERROR.
"""

from __future__ import annotations

import argparse
import base64
import http.client
import json
import math
import os
import select
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

from bench import maps
from bench.planner_bench import (
    common_flags,
    load_average,
    log,
    machine_line,
    settings_from,
    timing_line,
    wanted,
    write_outputs,
)
from bench.planners import Case, Outcome, make_problem, planner_call
from bench.tables import Column, Report, Table, ms, number
from bench.targets import MIN_NOTE, Target, ms_target, ratio_target, targets_table
from bench.timing import RowSet, Settings
from bench.transport import child_env, percentile
from wayplan.engine import Engine
from wayplan.models import PlanRequest
from wayplan.settings import WayplanSettings

LONG_PATH_MAPS = ("serpentine1000", "maze1000")
ENCODINGS = ("json", "base64")
NEW_CONNECTION = "http, new connection"
REFERENCE = ("pyastar2d", "always")
PLANNER = ("astar planner call", "-")
ENGINE_NET = ("engine.plan - decode_ms", "-")
CONCURRENT_PLANS = 4
PROBE_INTERVAL_S = 0.01
IDLE_PROBE_S = 1.5


def _reply_fields(encoding: str) -> dict:
    """``json`` is the default: the request leaves the field out, as a client would."""
    return {} if encoding == "json" else {"path_encoding": encoding}


def _pose_count(poses) -> int | None:
    """Poses as a JSON list, or base64 of float64 [x, y, yaw] x N."""
    if isinstance(poses, list):
        return len(poses)
    if isinstance(poses, str):
        return len(base64.b64decode(poses)) // 24
    return None


def reply_outcome(payload: bytes) -> Outcome:
    """The checks' view of a plan reply (parsed untimed)."""
    reply = json.loads(payload)
    if reply.get("status") != "SUCCEEDED":
        raise RuntimeError(f"status {reply.get('status')}: {str(reply.get('message'))[:160]}")
    poses = _pose_count(reply.get("path", {}).get("poses"))
    return Outcome(
        cost=reply.get("cost"),
        expanded=reply.get("expanded"),
        extra={"poses": poses, "bytes": len(payload)},
    )


def in_process_engine(engine: Engine, body: bytes) -> Case:
    request = PlanRequest.model_validate_json(body)

    def finish(result) -> Outcome:
        return Outcome(
            cost=result.cost, expanded=result.expanded, extra={"poses": len(result.path.poses)}
        )

    return Case(lambda: engine.plan(request), finish)


class Service:
    """The child server (HTTP and, unless told, Zenoh) and the Zenoh client session, for
    the whole run; the cases that call it."""

    def __init__(self, *, zenoh_on: bool) -> None:
        from bench.http_bench import HttpServer
        from bench.zenoh_bench import free_endpoint, zenoh_env

        workers = max(1, os.cpu_count() or 1)
        self.workers = workers
        self.endpoint = free_endpoint() if zenoh_on else None
        self.server = HttpServer(workers, zenoh_env(self.endpoint) if zenoh_on else None)
        self.session = None
        self._open: list[http.client.HTTPConnection] = []
        if zenoh_on:
            import zenoh

            from bench.zenoh_bench import REPLICA, wait_for_token
            from wayplan_client.zenoh import client_config

            self.session = zenoh.open(client_config([self.endpoint]))
            if not wait_for_token(self.session, REPLICA, 120.0):
                self.close()
                raise RuntimeError("the Zenoh replica did not come up in 120 s")

    def connection(self) -> http.client.HTTPConnection:
        return http.client.HTTPConnection("127.0.0.1", self.server.port, timeout=120)

    def http_case(self, body: bytes, *, new_connection: bool = False) -> Case:
        """The round trip over one kept-alive connection per row, as ``HttpClient``
        keeps one; if the server closed it while the row was idle (its keep-alive
        timeout), that sample reconnects and counts it. ``new_connection``: a fresh
        connection for every call instead, whose TCP windows start small."""
        from bench.http_bench import post_plan

        kept: list[http.client.HTTPConnection] = []

        def run() -> bytes:
            if new_connection:
                connection = self.connection()
                try:
                    return post_plan(connection, body)
                finally:
                    connection.close()
            if kept and _closed_while_idle(kept[0]):
                kept.pop().close()
            if not kept:
                kept.append(self.connection())
                self._open.append(kept[0])
            return post_plan(kept[0], body)

        return Case(run, reply_outcome)

    def zenoh_case(self, body: bytes) -> Case:
        from bench.zenoh_bench import get_plan

        session = self.session
        return Case(lambda: get_plan(session, body), reply_outcome)

    def close(self) -> None:
        for connection in self._open:
            connection.close()
        if self.session is not None:
            self.session.close()
        self.server.stop()


def _closed_while_idle(connection: http.client.HTTPConnection) -> bool:
    """An idle connection's socket is readable only when the server has closed it."""
    sock = connection.sock
    return sock is None or bool(select.select([sock], [], [], 0)[0])


def cli_case(map_file: Path, bm: maps.BenchMap) -> Case:
    """``python -m wayplan plan ... --json`` in a subprocess, this checkout on its path."""
    command = [
        sys.executable,
        "-m",
        "wayplan",
        "plan",
        "--map",
        str(map_file),
        "--start-cell",
        f"{bm.start[0]},{bm.start[1]}",
        "--goal-cell",
        f"{bm.goal[0]},{bm.goal[1]}",
        "--deadline-ms",
        "60000",
        "--json",
    ]
    env = child_env()

    def run() -> bytes:
        done = subprocess.run(command, env=env, capture_output=True, timeout=300, check=False)
        if done.returncode != 0:
            tail = done.stderr[-200:].decode(errors="replace")
            raise RuntimeError(f"exit {done.returncode}: {tail}")
        return done.stdout

    return Case(run, reply_outcome)


class EndToEnd(RowSet):
    """One map's (or graph's) end-to-end rows."""

    def __init__(self, name: str, description: str, settings: Settings, log):
        super().__init__(settings, log)
        self.name = name
        self.description = description

    @property
    def label(self) -> str:
        return self.name


def check_reply(rows: RowSet, key, ref_key=PLANNER) -> None:
    """Pose count and cost of a reply against our planner call's path."""
    row, out, ref = rows.row(key), rows.outcomes.get(key), rows.outcomes.get(ref_key)
    if row is None or out is None or ref is None:
        return
    want = len(ref.cells) if ref.cells is not None else ref.extra.get("poses")
    got = out.extra.get("poses")
    if got != want:
        rows.mismatch(row, f"{got} poses, the planner call's path has {want}")
    elif out.cost is not None and ref.cost is not None:
        if math.isclose(out.cost, ref.cost, rel_tol=1e-9):
            row.note.append(f"{got:,} poses, cost = planner call ✓")
        else:
            rows.mismatch(row, f"cost {out.cost} != planner call {ref.cost}")
    if "bytes" in out.extra:
        row.note.append(f"reply {out.extra['bytes'] / 1e6:.2f} MB")


def plan_bodies(bm: maps.BenchMap) -> dict[str, bytes]:
    return {
        enc: json.dumps(maps.plan_request(bm, **_reply_fields(enc))).encode() for enc in ENCODINGS
    }


def transport_rows(
    rows: RowSet,
    bm: maps.BenchMap,
    service: Service | None,
    map_dir: Path | None,
    *,
    key: Callable[[str, str], tuple[str, str]],
    ref_key,
    compare: tuple[str, ...] = (),
) -> None:
    """The end-to-end rows of a long-path map (HTTP and Zenoh with both replies, the
    CLI), each reply checked against ``ref_key`` (our planner call); ``key(kind,
    encoding)`` names a row, as the table it joins names its rows."""
    body = plan_bodies(bm)
    cases: list[tuple[str, str, Callable[[], Case]]] = []
    if service is not None:
        cases += [("http", enc, lambda enc=enc: service.http_case(body[enc])) for enc in ENCODINGS]
        cases += [
            (NEW_CONNECTION, enc, lambda enc=enc: service.http_case(body[enc], new_connection=True))
            for enc in ENCODINGS
        ]
        if service.session is not None:
            cases += [
                ("zenoh get", enc, lambda enc=enc: service.zenoh_case(body[enc]))
                for enc in ENCODINGS
            ]
    if map_dir is not None:
        map_file = map_dir / f"{bm.name}.json"
        map_file.write_text(json.dumps(maps.occupancy_spec(bm.cost)))
        cases.append(("cli", "json", lambda: cli_case(map_file, bm)))
    for kind, encoding, make in cases:
        row_key = key(kind, encoding)
        rows.add(*row_key, make(), ours=True, compare=compare, may_fail=True)
        check_reply(rows, row_key, ref_key)


def long_path_rows(
    bm: maps.BenchMap,
    engine: Engine,
    service: Service | None,
    map_dir: Path | None,
    settings: Settings,
) -> EndToEnd:
    from bench import peers

    run = EndToEnd(bm.name, bm.description, settings, log)
    try:
        import pyastar2d  # noqa: F401
    except ImportError:
        run.skip("pyastar2d", "pyastar2d not installed: no reference (pip install pyastar2d)")
    else:
        r = run.add(*REFERENCE, peers.pyastar2d_call(bm.cost == 0, bm.start, bm.goal))
        r.note.append("in process; diagonal 1, corner cutting (an easier problem)")
    problem = make_problem(bm.cost, bm.start, bm.goal)
    run.add(*PLANNER, planner_call("astar", problem), ours=True)
    run.add("engine.plan", "-", in_process_engine(engine, plan_bodies(bm)["json"]), ours=True)
    check_reply(run, ("engine.plan", "-"))
    transport_rows(run, bm, service, map_dir, key=lambda kind, enc: (kind, enc), ref_key=PLANNER)
    run.time_rows()
    return run


def engine_overhead_rows(bm: maps.BenchMap, engine: Engine, settings: Settings) -> EndToEnd:
    """The engine's own time minus its map decode, against the planner call alone.
    Cheap rows, so three times the samples: the target is a ratio close to 1."""
    more = Settings(settings.repeat * 3, settings.budget_s, settings.min_sample_s)
    run = EndToEnd(bm.name, bm.description, more, log)
    problem = make_problem(bm.cost, bm.start, bm.goal)
    run.add(*PLANNER, planner_call("astar", problem), ours=True)
    request = PlanRequest.model_validate(maps.plan_request(bm))

    def plan():
        notes: dict = {}
        return engine.plan(request, notes=notes), notes

    def net_s(raw) -> float:
        result, notes = raw
        return (result.planning_time_ms - notes["decode_ms"]) / 1e3

    def finish(raw) -> Outcome:
        result, _ = raw
        return Outcome(result.cost, result.expanded, extra={"poses": len(result.path.poses)})

    r = run.add(*ENGINE_NET, Case(plan, finish, reported=net_s), ours=True)
    r.note.append("planning_time_ms - decode_ms, as the engine reports them")
    check_reply(run, ENGINE_NET)
    run.add("engine.plan", "-", Case(plan, finish), ours=True)
    run.time_rows()
    return run


def graph_rows(
    graph: maps.BenchGraph, engine: Engine, service: Service | None, settings: Settings
) -> tuple[EndToEnd, dict | None]:
    run = EndToEnd(graph.name, graph.description, settings, log)
    bodies = {enc: maps.graph_body(graph, **_reply_fields(enc)) for enc in ENCODINGS}
    run.add("engine.plan", "-", in_process_engine(engine, bodies["json"]), ours=True)
    if service is not None:
        for encoding in ENCODINGS:
            run.add("http", encoding, service.http_case(bodies[encoding]), ours=True, may_fail=True)
            check_reply(run, ("http", encoding), ("engine.plan", "-"))
    run.time_rows()
    probe = healthz_under_load(service, bodies["json"], settings) if service else None
    return run, probe


def healthz_under_load(service: Service, body: bytes, settings: Settings) -> dict:
    """``CONCURRENT_PLANS`` clients each send the graph plan ``rounds`` times at once
    while one more GETs /healthz every ``PROBE_INTERVAL_S``; the probe's first
    ``IDLE_PROBE_S``, before the plans start, is reported apart (the machine's floor)."""
    from bench.http_bench import post_plan

    rounds = 1 if settings.repeat <= 3 else 2
    log(f"  healthz probe: {CONCURRENT_PLANS} concurrent plans x {rounds}")
    stop = threading.Event()
    probes: list[float] = []
    plans: list[float] = []
    errors: list[str] = []
    lock = threading.Lock()

    def probe() -> None:
        connection = service.connection()
        while not stop.is_set():
            started = time.perf_counter()
            connection.request("GET", "/healthz")
            reply = connection.getresponse()
            reply.read()
            probes.append((time.perf_counter() - started) * 1e3)
            if reply.status != 200:
                errors.append(f"healthz {reply.status}")
            stop.wait(PROBE_INTERVAL_S)

    def client() -> None:
        connection = service.connection()
        for _ in range(rounds):
            started = time.perf_counter()
            try:
                post_plan(connection, body)
            except Exception as exc:  # reported with the figures
                with lock:
                    errors.append(f"{type(exc).__name__}: {exc}"[:200])
            with lock:
                plans.append((time.perf_counter() - started) * 1e3)

    # The floor first: the same probe with nothing else running on the server, which on
    # a machine shared with other work is not zero.
    prober = threading.Thread(target=probe)
    prober.start()
    stop.wait(IDLE_PROBE_S)
    idle = probes[:]
    probes.clear()
    clients = [threading.Thread(target=client) for _ in range(CONCURRENT_PLANS)]
    for thread in clients:
        thread.start()
    for thread in clients:
        thread.join()
    stop.set()
    prober.join()
    return {
        "plans": len(plans),
        "plan_p50_ms": statistics.median(plans) if plans else math.nan,
        "plan_max_ms": max(plans, default=math.nan),
        "probes": len(probes),
        "healthz_p50_ms": statistics.median(probes) if probes else math.nan,
        "healthz_p99_ms": percentile(probes, 0.99) if probes else math.nan,
        "healthz_max_ms": max(probes, default=math.nan),
        "idle_probes": len(idle),
        "idle_p50_ms": statistics.median(idle) if idle else math.nan,
        "idle_p99_ms": percentile(idle, 0.99) if idle else math.nan,
        "idle_max_ms": max(idle, default=math.nan),
        "errors": errors[:5],
    }


# -- tables and targets ------------------------------------------------------------------


def rows_table(run: EndToEnd, reference=REFERENCE) -> Table:
    ref = run.row(reference)
    ref_ms = ref.median_ms if ref is not None and ref.times else math.nan
    table = Table(
        [
            Column("row"),
            Column("reply"),
            Column("median ms", right=True),
            Column("min ms", right=True),
            Column("runs", right=True, markdown=False),
            Column(f"x {reference[0]}", right=True),
            Column("note", markdown=False),
        ],
        title=f"{run.name}: {run.description}",
    )
    for r in run.rows:
        relative = "" if math.isnan(ref_ms) or not r.times else f"{r.median_ms / ref_ms:.2f}x"
        table.add(
            r.solver,
            r.rule,
            ms(r.median_ms) if not r.error else "ERROR",
            ms(r.min_ms) if not r.error else "-",
            r.runs,
            relative,
            "; ".join(r.note),
            bold=r.ours,
        )
    return table


def probe_table(name: str, probe: dict) -> Table:
    table = Table(
        [
            Column("what"),
            Column("n", right=True),
            Column("p50 ms", right=True),
            Column("p99 ms", right=True),
            Column("max ms", right=True),
        ],
        title=f"{name}: GET /healthz every {PROBE_INTERVAL_S * 1e3:g} ms while "
        f"{CONCURRENT_PLANS} plans run at once over HTTP",
    )
    table.add(
        "/healthz, server idle (before the plans)",
        number(probe["idle_probes"]),
        ms(probe["idle_p50_ms"]),
        ms(probe["idle_p99_ms"]),
        ms(probe["idle_max_ms"]),
    )
    table.add(
        "/healthz",
        number(probe["probes"]),
        ms(probe["healthz_p50_ms"]),
        ms(probe["healthz_p99_ms"]),
        ms(probe["healthz_max_ms"]),
    )
    table.add(
        "graph plan (concurrent)",
        number(probe["plans"]),
        ms(probe["plan_p50_ms"]),
        "-",
        ms(probe["plan_max_ms"]),
    )
    return table


def e2e_targets(
    long_runs: list[EndToEnd],
    overhead: EndToEnd | None,
    graph_runs: list[tuple[EndToEnd, dict | None]],
) -> list[Target]:
    out = []
    for run in long_runs:
        for encoding, limit in (("json", 3.0), ("base64", 2.0)):
            out.append(
                ratio_target(
                    f"HTTP round trip, {encoding} reply <= {limit:g}x pyastar2d in process",
                    run.name,
                    limit,
                    run,
                    ("http", encoding),
                    REFERENCE,
                )
            )
    if overhead is not None:
        out.append(
            ratio_target(
                "engine planning_time_ms - decode_ms <= 1.15x the planner call",
                overhead.name,
                1.15,
                overhead,
                ENGINE_NET,
                PLANNER,
            )
        )
    for graph, probe in graph_runs:
        out.append(
            ms_target(
                "graph plan over HTTP (json reply) <= 300 ms",
                graph.name,
                300.0,
                graph,
                ("http", "json"),
            )
        )
        if probe is not None:
            error = "; ".join(probe["errors"]) or None
            out.append(
                Target(
                    f"/healthz p99 <= 50 ms while {CONCURRENT_PLANS} graph plans run",
                    graph.name,
                    50.0,
                    None if error else (probe["healthz_p99_ms"], None),
                    unit="ms",
                    error=error,
                )
            )
    return out


def parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m bench e2e",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    common_flags(parser, quick_help="3 timed runs, slow rows capped at 3 s (a few minutes)")
    parser.add_argument("--no-zenoh", action="store_true", help="skip the Zenoh rows")
    parser.add_argument("--no-cli", action="store_true", help="skip the command-line rows")
    parser.add_argument(
        "--no-server",
        action="store_true",
        help="in-process rows only (no child server: no HTTP, Zenoh or healthz figures)",
    )
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    from bench import peers
    from bench.planners import warm_up

    args = parse(list(sys.argv[1:] if argv is None else argv))
    settings = settings_from(args)
    t_start = time.perf_counter()
    load_at_start = load_average()
    log("compiling kernels ...")
    warm_up()
    engine = Engine(WayplanSettings(zenoh_enabled=False))
    service = None
    if not args.no_server:
        log("starting wayplan serve ...")
        service = Service(zenoh_on=not args.no_zenoh)
    factories: dict[str, Callable[[], maps.BenchMap]] = dict(maps.catalogue(movingai_limit=0))
    long_runs: list[EndToEnd] = []
    overhead = None
    graph_runs: list[tuple[EndToEnd, dict | None]] = []
    try:
        with tempfile.TemporaryDirectory(prefix="wayplan-bench-") as tmp:
            map_dir = None if args.no_cli else Path(tmp)
            for name in LONG_PATH_MAPS:
                if wanted(args, name):
                    log(name)
                    long_runs.append(
                        long_path_rows(factories[name](), engine, service, map_dir, settings)
                    )
        if wanted(args, "random1000"):
            log("random1000 (engine overhead)")
            overhead = engine_overhead_rows(factories["random1000"](), engine, settings)
        for form in maps.GRAPH_FORMS:
            chain = maps.chain_graph(form=form)
            if wanted(args, chain.name):
                log(chain.name)
                graph_runs.append(graph_rows(chain, engine, service, settings))
    finally:
        if service is not None:
            service.close()

    graphs = [graph for graph, _ in graph_runs]
    runs = [*long_runs, *([overhead] if overhead is not None else []), *graphs]
    if not runs:
        log("no case matches --only")
        return 2
    report = Report()
    report.text("# wayplan end-to-end benchmark", markdown=False)
    report.text(
        "\n".join(
            [
                machine_line(load_at_start),
                "peers: " + ", ".join(f"{k} {v}" for k, v in peers.versions().items()),
                timing_line(settings),
                f"server: wayplan serve, {service.workers if service else '-'} workers, "
                "HTTP on 127.0.0.1, Zenoh on a loopback endpoint; round trips to the last "
                "byte of the reply; '* ' marks our rows",
            ]
        ),
        markdown=False,
    )
    for run in long_runs:
        report.table(rows_table(run))
    if overhead is not None:
        report.table(rows_table(overhead, PLANNER))
    for graph, probe in graph_runs:
        report.table(rows_table(graph, ("engine.plan", "-")))
        if probe is not None:
            report.table(probe_table(graph.name, probe))
    items = e2e_targets(long_runs, overhead, graph_runs)
    report.table(targets_table(items))
    report.text(MIN_NOTE, markdown=False)
    mismatches = [m for run in runs for m in run.mismatches]
    if mismatches:
        report.text("## correctness\n\n" + "\n".join(f"MISMATCH {m}" for m in mismatches))
    report.text(
        f"total wall time {time.perf_counter() - t_start:.0f} s; load average "
        f"{load_average()} at the end, on {os.cpu_count()} CPUs",
        markdown=False,
    )
    data = {
        "settings": vars(settings),
        "cases": [
            {
                "name": run.name,
                "description": run.description,
                "rows": [r.as_json() for r in run.rows],
            }
            for run in runs
        ],
        "healthz_under_load": {graph.name: probe for graph, probe in graph_runs},
        "targets": [t.as_json() for t in items],
        "mismatches": mismatches,
    }
    write_outputs(args, report, data)
    return 1 if mismatches else 0


if __name__ == "__main__":
    sys.exit(main())
