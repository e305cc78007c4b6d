"""HTTP plan streams: many realtime robots on one service at once.

    python -m bench http-stream [--streams N] [--rate HZ] [--seconds S] [--processes P]
                           [--json OUT]

One child ``wayplan serve --no-zenoh`` (2 plan workers) on 127.0.0.1; ``P`` robot
processes (each its own GIL) open ``N / P`` realtime ``POST /v1/plan/stream`` streams
each, started a few milliseconds apart, and read them as NDJSON with
``AsyncHttpClient.plan_events`` for ``S`` seconds, then close them (the service must
end every one). Each stream asks for commands at ``rate`` Hz along a slow 3.6 m path
(0.1 m/s), so none ends before the window does. Reported:

* the command period a robot sees: every interval between two command arrivals once
  every stream is open and planned (the steady state), its jitter
  ``|interval - 1 / rate|`` at p50, p99 and max, over every stream;
* plans while the streams run: ``POST /v1/plan`` of a small plan, one at a time from
  the parent, p50 and p99, against the same with no stream open (a stream that is only
  pacing holds no plan worker, so these should stay close);
* ``streams_open`` and ``plans_in_flight`` from ``GET /v1/status`` at the peak and after
  every robot closed its streams.

The target (issue 11): 200 streams at 20 Hz with a jitter p99 <= 10 ms. Timings depend
on the machine's load: run it on a quiet one for the README.
"""

from __future__ import annotations

import argparse
import asyncio
import http.client
import json
import math
import multiprocessing
import os
import statistics
import sys
import time
from typing import Any

import numpy as np

from bench.http_bench import HttpServer

PLAN_WORKERS = 2
JITTER_P99_TARGET_MS = 10.0
ROOM = {
    "kind": "occupancy_grid",
    "width": 80,
    "height": 60,
    "resolution": 0.05,
    "data": [0] * (80 * 60),
}


def stream_request(rate_hz: float) -> dict[str, Any]:
    """A plan across an empty 4 x 3 m room, its commands paced at ``rate_hz``."""
    return {
        "map": ROOM,
        "start": {"x": 0.5, "y": 0.5},
        "goal": {"x": 3.5, "y": 2.5},
        "robot": {"radius": 0.1},
        "commands": {
            "rate_hz": rate_hz,
            "min_linear_speed": 0.05,
            "max_linear_speed": 0.1,
            "realtime": True,
        },
    }


SMALL_PLAN = json.dumps(
    {"map": ROOM, "start": {"cell": [1, 1]}, "goal": {"cell": [78, 58]}, "planner": "astar"}
).encode()


# ------------------------------------------------------------------ robots


async def robot_streams(
    url: str, count: int, rate_hz: float, seconds: float
) -> list[tuple[float, float]]:
    """Open ``count`` streams, read each for ``seconds`` from its first command; every
    interval between two commands (s), with when it ended (``time.monotonic()``)."""
    from wayplan_client import AsyncHttpClient, TimedTwist, WayplanError

    intervals: list[tuple[float, float]] = []
    body = stream_request(rate_hz)
    async with AsyncHttpClient(url, timeout_s=30) as client:

        async def one(delay: float) -> None:
            await asyncio.sleep(delay)
            while True:  # the plan workers may be BUSY at the start: retry
                events = client.plan_events(body)
                try:
                    ends, last = math.inf, None
                    async for item in events:
                        if not isinstance(item, TimedTwist):
                            continue
                        now = time.monotonic()
                        if last is None:  # the window starts at the first command
                            ends = now + seconds
                        else:
                            intervals.append((now, now - last))
                        last = now
                        if now >= ends:
                            break
                    return
                except WayplanError as error:
                    if error.code != "BUSY":
                        raise
                    await asyncio.sleep(0.05)
                finally:
                    await events.aclose()

        await asyncio.gather(*(one(i * 0.005) for i in range(count)))
    return intervals


def _robot_process(url: str, count: int, rate_hz: float, seconds: float, out: Any) -> None:
    out.send(asyncio.run(robot_streams(url, count, rate_hz, seconds)))
    out.close()


# ------------------------------------------------------------------ service


def _status(port: int) -> dict[str, int]:
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    connection.request("GET", "/v1/status")
    return json.loads(connection.getresponse().read())


def _plan_times(port: int, seconds: float) -> list[float]:
    """Small plans one after another for ``seconds``: each one's time (s)."""
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    headers = {"Content-Type": "application/json"}
    times, ends = [], time.monotonic() + seconds
    while time.monotonic() < ends:
        started = time.perf_counter()
        connection.request("POST", "/v1/plan", SMALL_PLAN, headers)
        reply = connection.getresponse()
        reply.read()
        assert reply.status == 200, reply.status
        times.append(time.perf_counter() - started)
    return times


def run(args: argparse.Namespace) -> dict[str, Any]:
    with HttpServer(PLAN_WORKERS) as server:
        url = f"http://127.0.0.1:{server.port}"
        idle_plans = _plan_times(server.port, 2.0)
        share = [args.streams // args.processes] * args.processes
        for i in range(args.streams % args.processes):
            share[i] += 1
        context = multiprocessing.get_context("spawn")
        pipes, robots = [], []
        for count in share:
            receive, send = context.Pipe(duplex=False)
            robot = context.Process(
                target=_robot_process, args=(url, count, args.rate, args.seconds, send)
            )
            robot.start()
            pipes.append(receive)
            robots.append(robot)
        # The steady state: every stream open, only pacing (the start's plans are over).
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:
            peak = _status(server.port)
            if peak["streams_open"] >= args.streams and not peak["plans_in_flight"]:
                break
            time.sleep(0.05)
        steady = time.monotonic()
        busy_plans = _plan_times(server.port, args.seconds / 3)
        timed = [item for pipe in pipes for item in pipe.recv()]
        intervals = [interval for at, interval in timed if at > steady]
        for robot in robots:
            robot.join(timeout=60)
        closed_at = time.monotonic()
        while _status(server.port)["streams_open"] and time.monotonic() - closed_at < 10:
            time.sleep(0.05)
        after = _status(server.port)
        after["seconds_to_close"] = round(time.monotonic() - closed_at, 3)
    period = 1.0 / args.rate
    jitter_ms = [abs(i - period) * 1000.0 for i in intervals]
    return {
        "cpus": os.cpu_count(),
        "load_average": os.getloadavg(),
        "streams": args.streams,
        "processes": args.processes,
        "rate_hz": args.rate,
        "seconds": args.seconds,
        "intervals": len(intervals),
        "period_ms_median": statistics.median(intervals) * 1000.0,
        "jitter_ms": {**_quantiles(jitter_ms, scale=1.0), "max": max(jitter_ms)},
        "plan_ms_idle": _quantiles(idle_plans),
        "plan_ms_streaming": _quantiles(busy_plans),
        "status_at_peak": peak,
        "status_after": after,
    }


def _quantiles(values: list[float], scale: float = 1000.0) -> dict[str, float]:
    """n, p50 and p99 of ``values`` times ``scale`` (seconds to ms by default)."""
    scaled = np.asarray(values) * scale
    return {
        "n": len(scaled),
        "p50": float(np.percentile(scaled, 50)),
        "p99": float(np.percentile(scaled, 99)),
    }


def report_text(report: dict[str, Any]) -> str:
    jitter = report["jitter_ms"]
    verdict = "PASS" if jitter["p99"] <= JITTER_P99_TARGET_MS else "MISS"
    idle, busy = report["plan_ms_idle"], report["plan_ms_streaming"]
    return "\n".join(
        [
            f"{report['streams']} realtime HTTP streams at {report['rate_hz']:g} Hz for "
            f"{report['seconds']:g} s from {report['processes']} robot processes "
            f"({report['cpus']} CPUs, load {report['load_average'][0]:.1f})",
            f"  command intervals: {report['intervals']}, median "
            f"{report['period_ms_median']:.2f} ms",
            f"  jitter |interval - period|: p50 {jitter['p50']:.2f} ms, p99 "
            f"{jitter['p99']:.2f} ms, max {jitter['max']:.2f} ms "
            f"(target p99 <= {JITTER_P99_TARGET_MS:g} ms: {verdict})",
            f"  small plans idle: p50 {idle['p50']:.2f} ms, p99 {idle['p99']:.2f} ms "
            f"(n {idle['n']}); while streaming: p50 {busy['p50']:.2f} ms, p99 "
            f"{busy['p99']:.2f} ms (n {busy['n']})",
            f"  status at the peak: {report['status_at_peak']}",
            f"  status after the robots left: {report['status_after']}",
        ]
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench http-stream", description=__doc__)
    parser.add_argument("--streams", type=int, default=200)
    parser.add_argument("--rate", type=float, default=20.0)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--processes", type=int, default=4)
    parser.add_argument("--json", metavar="OUT")
    args = parser.parse_args(argv)
    report = run(args)
    print(report_text(report))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as out:
            json.dump(report, out, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
