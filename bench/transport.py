"""What the HTTP and Zenoh benchmarks share: the cases, the timing loops, the child
server process and the report table.

Each transport benchmark supplies one "call factory" per mode (a function that makes
one ready-to-call request function per client thread) and a child process serving it.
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
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bench import maps
from bench.tables import Column, Table, render_text
from wayplan.engine import Engine
from wayplan.models import PlanRequest
from wayplan.transports import codec

ROOT = Path(__file__).resolve().parents[1]

Call = Callable[[], None]
CallFactory = Callable[[], Call]


# ------------------------------------------------------------------- cases


def _body(size: int, encoding: str) -> bytes:
    bm = maps.random_occupancy(size, seed=size)
    return json.dumps(maps.plan_request(bm, map_encoding=encoding, planner="astar")).encode()


@dataclass(frozen=True)
class Case:
    name: str
    body: bytes
    requests: dict[int, int]  # concurrency -> how many requests to time

    @property
    def overhead_pairs(self) -> int:
        return self.requests[1] // 2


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


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


def measure(case: Case, mode: str, concurrency: int, call_factory: CallFactory) -> Row:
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
        percentile(flat, 0.99),
    )


def in_process(engine: Engine, case: Case) -> CallFactory:
    """The baseline: ``Engine.plan`` on the already decoded request."""
    request = codec.decode(PlanRequest, case.body)

    def factory() -> Call:
        def call() -> None:
            result = engine.plan(request)
            assert result.status == "SUCCEEDED", result.message

        return call

    return factory


def paired_overhead(remote: CallFactory, local: CallFactory, pairs: int) -> dict[str, float]:
    """Remote and in-process calls alternated one by one, so a load change on the machine
    hits both alike; the overhead is the difference of their medians."""
    remote_call, local_call = remote(), local()
    remote_call()  # warm the connection
    remote_ms: list[float] = []
    local_ms: list[float] = []
    for _ in range(pairs):
        for call, out in ((remote_call, remote_ms), (local_call, local_ms)):
            started = time.perf_counter()
            call()
            out.append((time.perf_counter() - started) * 1000.0)
    remote_p50, local_p50 = statistics.median(remote_ms), statistics.median(local_ms)
    return {
        "remote_p50_ms": remote_p50,
        "remote_p99_ms": percentile(remote_ms, 0.99),
        "in_process_p50_ms": local_p50,
        "overhead_ms": remote_p50 - local_p50,
        "overhead_min_ms": min(remote_ms) - min(local_ms),
        "pairs": pairs,
    }


# ------------------------------------------------------------------ server


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def child_env(extra: dict[str, str] | None = None) -> dict[str, str]:
    """This environment with this checkout's service and client first on the path."""
    path = [str(ROOT / "service"), str(ROOT / "clients"), os.environ.get("PYTHONPATH")]
    return {**os.environ, **(extra or {}), "PYTHONPATH": os.pathsep.join(filter(None, path))}


class ChildServer:
    """``python -m wayplan serve ARGS`` in a child process (its own GIL), with this
    checkout on its path; SIGTERM by its pid on exit, then SIGKILL if it lingers."""

    def __init__(self, args: Sequence[str], env: dict[str, str], log: Path | None = None) -> None:
        """``log``: a file for the child's output (its log lines), else none is kept."""
        self._log = log.open("wb") if log is not None else None
        output = self._log if self._log is not None else subprocess.DEVNULL
        self.process = subprocess.Popen(
            [sys.executable, "-m", "wayplan", "serve", *args],
            env=child_env(env),
            stdout=output,
            stderr=output,
        )

    def wait_ready(self, is_ready: Callable[[], bool], timeout_s: float = 120.0) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError("wayplan serve exited during start-up")
            if is_ready():
                return
            time.sleep(0.1)
        self.stop()
        raise RuntimeError(f"wayplan serve did not become ready in {timeout_s:g} s")

    def stop(self) -> None:
        self.process.terminate()
        try:
            self.process.wait(timeout=15)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait(timeout=5)
        if self._log is not None:
            self._log.close()

    def __enter__(self) -> ChildServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


# ------------------------------------------------------------------ report


def print_rows(title: str, report: dict[str, Any]) -> None:
    table = Table(
        [
            Column("case"),
            Column("mode"),
            Column("conc", right=True),
            Column("n", right=True),
            Column("req/s", right=True),
            Column("p50 ms", right=True),
            Column("p99 ms", right=True),
        ],
        title=f"{title} ({report['cpus']} CPUs, {report['workers']} workers; "
        "in-process = Engine.plan on the decoded request)",
    )
    for r in report["rows"]:
        table.add(
            r["case"],
            r["mode"],
            str(r["concurrency"]),
            str(r["requests"]),
            f"{r['rps']:.1f}",
            f"{r['p50_ms']:.3f}",
            f"{r['p99_ms']:.3f}",
        )
    print(render_text(table))


def run_cli(
    argv: list[str] | None,
    prog: str,
    doc: str | None,
    run: Callable[[argparse.Namespace], dict[str, Any]],
    print_report: Callable[[dict[str, Any]], None],
    extra: Callable[[argparse.ArgumentParser], None] | None = None,
) -> int:
    """The command line both transport benchmarks share: --quick, --json OUT."""
    parser = argparse.ArgumentParser(
        prog=prog, description=doc, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--quick", action="store_true", help="a quarter of the requests")
    parser.add_argument("--json", metavar="OUT", help="also write the figures as JSON")
    if extra is not None:
        extra(parser)
    args = parser.parse_args(argv)
    report = run(args)
    print_report(report)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    return 0
