"""HTTP benchmark: the service over HTTP against the same planning in-process, in one run.

    python -m bench http [--quick] [--json OUT]
    PYTHONPATH=service:clients:. python -m bench.http_bench [--quick] [--json OUT]

Starts ``wayplan serve`` (HTTP only) as a child process on 127.0.0.1 and a free port,
so the client threads here do not share a GIL with the server, and stops it at the end.
For a 64x64 plan (map data as a JSON list) and a 1000x1000 plan (base64), at
concurrency 1 and 8, it prints requests/s and p50/p99 latency over HTTP and
in-process (``Engine.plan`` on the decoded request), the HTTP overhead (p50 HTTP minus
p50 in-process, from HTTP and in-process calls alternated at concurrency 1) and the
time to decode the 1000x1000 base64 request.
Every loop runs a fixed number of requests.
"""

from __future__ import annotations

import argparse
import base64
import http.client
import json
import os
import socket
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from wayplan import maps
from wayplan.engine import Engine
from wayplan.models import PlanRequest
from wayplan.settings import WayplanSettings
from wayplan.transports import codec

ROOT = Path(__file__).resolve().parents[1]
OVERHEAD_TARGET_MS = 2.0
DECODE_TARGET_MS = 10.0


# ------------------------------------------------------------------- cases


def _grid(size: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    grid = np.where(rng.random((size, size)) < 0.2, 100, 0).astype(np.int8)
    grid[0, 0] = grid[-1, -1] = 0
    return grid


def _body(size: int, encoding: str) -> bytes:
    grid = _grid(size, seed=size)
    data = (
        base64.b64encode(grid.tobytes()).decode()
        if encoding == "base64"
        else grid.ravel().astype(int).tolist()
    )
    return json.dumps(
        {
            "map": {
                "kind": "occupancy_grid",
                "width": size,
                "height": size,
                "resolution": 0.05,
                "encoding": encoding,
                "data": data,
            },
            "start": {"cell": [0, 0]},
            "goal": {"cell": [size - 1, size - 1]},
            "planner": "astar",
        }
    ).encode()


@dataclass(frozen=True)
class Case:
    name: str
    body: bytes
    requests: dict[int, int]  # concurrency -> how many requests to time


def cases(quick: bool) -> list[Case]:
    scale = 4 if quick else 1
    return [
        Case("64x64 json", _body(64, "json"), {1: 1000 // scale, 8: 2000 // scale}),
        Case("1000x1000 base64", _body(1000, "base64"), {1: 40 // scale, 8: 80 // scale}),
    ]


# ----------------------------------------------------------------- running


@dataclass
class Row:
    case: str
    mode: str
    concurrency: int
    requests: int
    rps: float
    p50_ms: float
    p99_ms: float


def _percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


def _measure(
    case: Case, mode: str, concurrency: int, call_factory: Callable[[], Callable[[], None]]
) -> Row:
    """Run ``case.requests[concurrency]`` calls spread over ``concurrency`` threads."""
    total = case.requests[concurrency]
    share = [total // concurrency + (i < total % concurrency) for i in range(concurrency)]
    latencies: list[list[float]] = [[] for _ in range(concurrency)]
    calls = [call_factory() for _ in range(concurrency)]
    for call in calls:  # warm connections and caches outside the timed window
        call()
    barrier = threading.Barrier(concurrency + 1)

    def worker(i: int) -> None:
        barrier.wait()
        for _ in range(share[i]):
            started = time.perf_counter()
            calls[i]()
            latencies[i].append((time.perf_counter() - started) * 1000.0)

    threads = [threading.Thread(target=worker, args=(i,)) for i in range(concurrency)]
    for thread in threads:
        thread.start()
    barrier.wait()
    started = time.perf_counter()
    for thread in threads:
        thread.join()
    elapsed = time.perf_counter() - started
    flat = [x for chunk in latencies for x in chunk]
    return Row(
        case.name,
        mode,
        concurrency,
        len(flat),
        len(flat) / elapsed,
        statistics.median(flat),
        _percentile(flat, 0.99),
    )


def _in_process(engine: Engine, case: Case) -> Callable[[], Callable[[], None]]:
    request = codec.decode(PlanRequest, case.body)

    def factory() -> Callable[[], None]:
        def call() -> None:
            result = engine.plan(request)
            assert result.status == "SUCCEEDED", result.message

        return call

    return factory


def _over_http(port: int, case: Case) -> Callable[[], Callable[[], None]]:
    headers = {"Content-Type": "application/json"}

    def factory() -> Callable[[], None]:
        connection = http.client.HTTPConnection("127.0.0.1", port, timeout=60)

        def call() -> None:
            connection.request("POST", "/v1/plan", body=case.body, headers=headers)
            reply = connection.getresponse()
            payload = reply.read()
            assert reply.status == 200 and b'"SUCCEEDED"' in payload[:64], payload[:200]

        return call

    return factory


def paired_overhead(engine: Engine, port: int, case: Case, pairs: int) -> dict[str, float]:
    """HTTP and in-process calls alternated one by one, so a load change on the machine
    hits both alike; the overhead is the difference of their medians."""
    over_http, in_process = _over_http(port, case)(), _in_process(engine, case)()
    http_ms: list[float] = []
    local_ms: list[float] = []
    for _ in range(pairs):
        for call, out in ((over_http, http_ms), (in_process, local_ms)):
            started = time.perf_counter()
            call()
            out.append((time.perf_counter() - started) * 1000.0)
    http_p50, local_p50 = statistics.median(http_ms), statistics.median(local_ms)
    return {
        "http_p50_ms": http_p50,
        "in_process_p50_ms": local_p50,
        "overhead_ms": http_p50 - local_p50,
        "pairs": pairs,
    }


def decode_times(case: Case, settings: WayplanSettings, repeat: int) -> dict[str, float]:
    """Median ms to validate the request JSON and to decode its map into a Grid."""
    parse, grid = [], []
    for _ in range(repeat):
        started = time.perf_counter()
        request = codec.decode(PlanRequest, case.body)
        middle = time.perf_counter()
        maps.decode_map(request.map, max_cells=settings.max_cells)
        done = time.perf_counter()
        parse.append((middle - started) * 1000.0)
        grid.append((done - middle) * 1000.0)
    return {
        "request_json_ms": statistics.median(parse),
        "map_decode_ms": statistics.median(grid),
        "total_ms": statistics.median([a + b for a, b in zip(parse, grid, strict=True)]),
    }


# ------------------------------------------------------------------ server


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


class ServerProcess:
    """``wayplan serve`` on 127.0.0.1 in a child process; stopped (by its pid) on exit."""

    def __init__(self, workers: int) -> None:
        self.port = _free_port()
        env = {
            **os.environ,
            "WAYPLAN_ZENOH_ENABLED": "false",
            "WAYPLAN_WORKERS": str(workers),
            "WAYPLAN_QUEUE_LENGTH": "64",
            "PYTHONPATH": os.pathsep.join(
                filter(
                    None,
                    [str(ROOT / "service"), str(ROOT / "clients"), os.environ.get("PYTHONPATH")],
                )
            ),
        }
        self.process = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "wayplan",
                "serve",
                "--host",
                "127.0.0.1",
                "--port",
                str(self.port),
                "--no-zenoh",
            ],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )

    def __enter__(self) -> ServerProcess:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError("wayplan serve exited during start-up")
            try:
                connection = http.client.HTTPConnection("127.0.0.1", self.port, timeout=2)
                connection.request("GET", "/readyz")
                if connection.getresponse().status == 200:
                    return self
            except OSError:
                pass
            time.sleep(0.1)
        self.__exit__()
        raise RuntimeError("wayplan serve did not become ready in 120 s")

    def __exit__(self, *exc: object) -> None:
        self.process.terminate()
        try:
            self.process.wait(timeout=15)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait(timeout=5)


# ------------------------------------------------------------------ report


def run(quick: bool) -> dict:
    workers = max(1, os.cpu_count() or 1)
    settings = WayplanSettings(zenoh_enabled=False, workers=workers)
    engine = Engine(settings)
    engine.warmup()
    rows: list[Row] = []
    overhead: dict[str, dict[str, float]] = {}
    with ServerProcess(workers) as server:
        for case in cases(quick):
            for concurrency in sorted(case.requests):
                rows.append(_measure(case, "in-process", concurrency, _in_process(engine, case)))
                rows.append(_measure(case, "http", concurrency, _over_http(server.port, case)))
            pairs = case.requests[1] // 2
            overhead[case.name] = paired_overhead(engine, server.port, case, pairs=pairs)
    big = next(c for c in cases(quick) if c.name.startswith("1000x1000"))
    decode = decode_times(big, settings, repeat=10 if quick else 30)
    return {
        "cpus": os.cpu_count(),
        "workers": workers,
        "rows": [asdict(r) for r in rows],
        "overhead_p50_ms": overhead,
        "decode_1000x1000_base64": decode,
    }


def print_report(report: dict) -> None:
    print(
        f"Wayplan HTTP benchmark ({report['cpus']} CPUs, {report['workers']} workers; "
        "in-process = Engine.plan on the decoded request)"
    )
    header = (
        f"{'case':<18} {'mode':<11} {'conc':>4} {'n':>5} {'req/s':>8} {'p50 ms':>8} {'p99 ms':>8}"
    )
    print(header)
    print("-" * len(header))
    for r in report["rows"]:
        print(
            f"{r['case']:<18} {r['mode']:<11} {r['concurrency']:>4} {r['requests']:>5} "
            f"{r['rps']:>8.1f} {r['p50_ms']:>8.3f} {r['p99_ms']:>8.3f}"
        )
    print()
    for case, o in report["overhead_p50_ms"].items():
        target = f"; target <= {OVERHEAD_TARGET_MS:g} ms" if case.startswith("64x64") else ""
        print(
            f"HTTP overhead, {case}: {o['overhead_ms']:.3f} ms (p50 {o['http_p50_ms']:.3f} "
            f"over HTTP - {o['in_process_p50_ms']:.3f} in-process, {o['pairs']} alternated "
            f"pairs at concurrency 1{target})"
        )
    d = report["decode_1000x1000_base64"]
    print(
        f"1000x1000 base64 request decode: {d['total_ms']:.2f} ms (JSON + validation "
        f"{d['request_json_ms']:.2f} ms, base64 -> grid {d['map_decode_ms']:.2f} ms; "
        f"target <= {DECODE_TARGET_MS:g} ms)"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m bench http",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--quick", action="store_true", help="a quarter of the requests")
    parser.add_argument("--json", metavar="OUT", help="also write the figures as JSON")
    args = parser.parse_args(argv)
    report = run(args.quick)
    print_report(report)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
