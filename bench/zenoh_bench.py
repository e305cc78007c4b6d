"""Zenoh benchmark: plan round trips over Zenoh against in-process planning and HTTP, in one run.

    python -m bench zenoh [--quick] [--json OUT] [--no-http]
    PYTHONPATH=service:clients:. python -m bench.zenoh_bench [--quick] [--json OUT]

Starts ``wayplan serve --no-http`` as a child process (its own GIL) listening on
``tcp/127.0.0.1:<free port>``, multicast scouting off, and times, for the cases of
``bench/http_bench.py`` (a 64x64 plan with the map as a JSON list, a 1000x1000 plan
as base64) at concurrency 1 and 8:

* ``in-process``: ``Engine.plan`` on the decoded request (the baseline),
* ``zenoh get``: a plain ``session.get`` on ``wayplan/replica/<id>/plan`` with
  ``ConsolidationMode.NONE``, stopped at the ``kind=result`` reply,
* ``zenoh client``: ``ZenohClient.plan`` (replica choice, failover bookkeeping and
  parsing the reply into a ``PlanResult``),
* ``http``: the HTTP benchmark's own calls against its own ``wayplan serve --no-zenoh``
  child, run after the Zenoh one so the two servers never compete.

The Zenoh overhead is p50(zenoh get) - p50(in-process) from the two alternated one by
one at concurrency 1, as the HTTP benchmark computes its own. Every loop runs a fixed
number of requests.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

import zenoh

from bench.http_bench import Case, Row, _in_process, _measure, cases
from wayplan.engine import Engine
from wayplan.settings import WayplanSettings
from wayplan.transports.zenoh_protocol import Keys
from wayplan_client.zenoh import ZenohClient, client_config

ROOT = Path(__file__).resolve().parents[1]
OVERHEAD_TARGET_MS = 1.0
REPLICA = "bench"
RESULT = b"kind=result"


def _free_endpoint() -> str:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{sock.getsockname()[1]}"


class ZenohServer:
    """``wayplan serve --no-http`` in a child process; SIGTERM (by its pid) on exit."""

    def __init__(self, workers: int) -> None:
        self.endpoint = _free_endpoint()
        env = {
            **os.environ,
            "WAYPLAN_ZENOH_LISTEN": self.endpoint,
            "WAYPLAN_ZENOH_CONNECT": "",
            "WAYPLAN_REPLICA_ID": REPLICA,
            "WAYPLAN_WORKERS": str(workers),
            "WAYPLAN_QUEUE_LENGTH": "64",
            # INFO, the default: the one log line per query is part of what is timed, as
            # in the HTTP benchmark's server.
            "WAYPLAN_LOG_LEVEL": "INFO",
            "PYTHONPATH": os.pathsep.join(
                filter(
                    None,
                    [str(ROOT / "service"), str(ROOT / "clients"), os.environ.get("PYTHONPATH")],
                )
            ),
        }
        self.process = subprocess.Popen(
            [sys.executable, "-m", "wayplan", "serve", "--no-http"],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )

    def __enter__(self) -> ZenohServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.process.terminate()
        try:
            self.process.wait(timeout=15)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait(timeout=5)


def wait_for_token(session: zenoh.Session, replica: str, timeout_s: float) -> bool:
    seen = threading.Event()
    keys = Keys()

    def on_sample(sample: zenoh.Sample) -> None:
        alive = sample.kind == zenoh.SampleKind.PUT
        if alive and keys.replica_of_alive(str(sample.key_expr)) == replica:
            seen.set()

    subscriber = session.liveliness().declare_subscriber(keys.alive_any, on_sample, history=True)
    try:
        return seen.wait(timeout_s)
    finally:
        subscriber.undeclare()


def _over_zenoh(session: zenoh.Session, case: Case) -> Callable[[], Callable[[], None]]:
    key = Keys().replica_service(REPLICA, "plan")

    def factory() -> Callable[[], None]:
        def call() -> None:
            for reply in session.get(
                key,
                payload=case.body,
                encoding=zenoh.Encoding.APPLICATION_JSON,
                consolidation=zenoh.ConsolidationMode.NONE,
                timeout=60.0,
            ):
                sample = reply.ok
                if sample is None:
                    raise RuntimeError(reply.err.payload.to_string()[:200])
                attachment = sample.attachment
                if attachment is not None and attachment.to_bytes().startswith(RESULT):
                    assert b'"SUCCEEDED"' in sample.payload.to_bytes()[:64]
                    return
            raise RuntimeError("no result reply")

        return call

    return factory


def _over_client(client: ZenohClient, case: Case) -> Callable[[], Callable[[], None]]:
    def factory() -> Callable[[], None]:
        def call() -> None:
            result = client.plan(json.loads(case.body))
            assert result.status == "SUCCEEDED", result.message

        return call

    return factory


def paired_overhead(
    engine: Engine, session: zenoh.Session, case: Case, pairs: int
) -> dict[str, float]:
    """Zenoh gets and in-process plans alternated one by one; overhead = p50 difference."""
    over_zenoh, in_process = _over_zenoh(session, case)(), _in_process(engine, case)()
    over_zenoh()  # warm
    zenoh_ms: list[float] = []
    local_ms: list[float] = []
    for _ in range(pairs):
        for call, out in ((over_zenoh, zenoh_ms), (in_process, local_ms)):
            started = time.perf_counter()
            call()
            out.append((time.perf_counter() - started) * 1000.0)
    ordered = sorted(zenoh_ms)
    zenoh_p50, local_p50 = statistics.median(zenoh_ms), statistics.median(local_ms)
    return {
        "zenoh_p50_ms": zenoh_p50,
        "zenoh_p99_ms": ordered[min(len(ordered) - 1, round(0.99 * (len(ordered) - 1)))],
        "in_process_p50_ms": local_p50,
        "overhead_ms": zenoh_p50 - local_p50,
        "pairs": pairs,
    }


def run(quick: bool, with_http: bool) -> dict:
    workers = max(1, os.cpu_count() or 1)
    settings = WayplanSettings(zenoh_enabled=False, workers=workers)
    engine = Engine(settings)
    engine.warmup()
    rows: list[Row] = []
    overhead: dict[str, dict[str, float]] = {}
    http_overhead: dict[str, dict[str, float]] = {}
    with ZenohServer(workers) as server:
        session = zenoh.open(client_config([server.endpoint]))
        try:
            if not wait_for_token(session, REPLICA, 120.0):
                raise RuntimeError("the Zenoh replica did not come up in 120 s")
            with ZenohClient(session=session) as client:
                for case in cases(quick):
                    for concurrency in sorted(case.requests):
                        rows.append(
                            _measure(case, "in-process", concurrency, _in_process(engine, case))
                        )
                        rows.append(
                            _measure(case, "zenoh get", concurrency, _over_zenoh(session, case))
                        )
                        rows.append(
                            _measure(case, "zenoh client", concurrency, _over_client(client, case))
                        )
                    pairs = case.requests[1] // 2
                    overhead[case.name] = paired_overhead(engine, session, case, pairs)
        finally:
            session.close()
    if with_http:
        from bench.http_bench import ServerProcess, _over_http
        from bench.http_bench import paired_overhead as http_paired

        with ServerProcess(workers) as http_server:
            for case in cases(quick):
                for concurrency in sorted(case.requests):
                    rows.append(
                        _measure(case, "http", concurrency, _over_http(http_server.port, case))
                    )
                http_overhead[case.name] = http_paired(
                    engine, http_server.port, case, pairs=case.requests[1] // 2
                )
    return {
        "cpus": os.cpu_count(),
        "workers": workers,
        "rows": [asdict(r) for r in rows],
        "zenoh_overhead_p50_ms": overhead,
        "http_overhead_p50_ms": http_overhead,
    }


def print_report(report: dict) -> None:
    print(
        f"Wayplan Zenoh benchmark ({report['cpus']} CPUs, {report['workers']} workers; "
        "in-process = Engine.plan on the decoded request)"
    )
    header = (
        f"{'case':<18} {'mode':<13} {'conc':>4} {'n':>5} {'req/s':>8} {'p50 ms':>8} {'p99 ms':>8}"
    )
    print(header)
    print("-" * len(header))
    for r in report["rows"]:
        print(
            f"{r['case']:<18} {r['mode']:<13} {r['concurrency']:>4} {r['requests']:>5} "
            f"{r['rps']:>8.1f} {r['p50_ms']:>8.3f} {r['p99_ms']:>8.3f}"
        )
    print()
    for case, o in report["zenoh_overhead_p50_ms"].items():
        target = f"; target <= {OVERHEAD_TARGET_MS:g} ms" if case.startswith("64x64") else ""
        line = (
            f"Zenoh overhead, {case}: {o['overhead_ms']:.3f} ms (p50 {o['zenoh_p50_ms']:.3f} "
            f"[p99 {o['zenoh_p99_ms']:.3f}] over Zenoh - {o['in_process_p50_ms']:.3f} "
            f"in-process, {o['pairs']} alternated pairs{target})"
        )
        http = report["http_overhead_p50_ms"].get(case)
        if http:
            line += f"; HTTP overhead {http['overhead_ms']:.3f} ms"
        print(line)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m bench zenoh",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--quick", action="store_true", help="a quarter of the requests")
    parser.add_argument("--no-http", action="store_true", help="skip the HTTP figures")
    parser.add_argument("--json", metavar="OUT", help="also write the figures as JSON")
    args = parser.parse_args(argv)
    report = run(args.quick, with_http=not args.no_http)
    print_report(report)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
