"""Stream benchmark: robot command streams over Zenoh under load, and what commands
cost a plan.

    python -m bench stream [--quick] [--json OUT] [--robots N] [--processes P]
                           [--path-m M] [--plan-nice N] [--no-streams]
    PYTHONPATH=service:clients:. python -m bench.stream_bench ...

Two parts, in one run:

* **Commands for a long path.** ``Engine.plan`` in process on office1100 (1100x1100 at
  0.05 m/cell, start and goal at the two ends of its corridor: a ~50 m path), with
  ``commands`` at 20 Hz and without, alternated one by one; the commands' own
  ``compute_time_ms`` (the follower's simulated run) and the difference of the medians.
  The target is <= 20 ms (issue 11).
* **Concurrent realtime streams.** One ``wayplan serve --no-http`` child (2 plan
  workers) and N robots (default 200) in P robot processes (default 4), each robot a
  realtime 20 Hz stream along its own ``--path-m`` corridor (default 8 m, about 17 s
  of commands), heartbeating every 0.25 s. The robots start over 2 s. At the receivers:
  the period jitter ``|interval - 50 ms|`` between a stream's consecutive commands
  (p50, p99, max over every interval of every stream; target p99 <= 10 ms), lost
  commands (received vs the final status's ``commands_sent``). Meanwhile this process
  times plan queries (a 256x256 random map, A*) against the same replica, idle before
  the streams and again while every stream runs: the plan workers stay free. The
  service's CPU time over the streaming window comes from ``/proc``.
"""

from __future__ import annotations

import argparse
import base64
import json
import os
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path
from tempfile import TemporaryDirectory
from typing import Any

import numpy as np
import zenoh

from bench import maps
from bench.tables import Column, Table, ms, render_text
from bench.targets import Target, targets_table
from bench.transport import ChildServer, child_env, percentile, run_cli
from bench.zenoh_bench import REPLICA, free_endpoint, get_plan, wait_for_token, zenoh_env
from wayplan.engine import Engine
from wayplan.models import PlanRequest
from wayplan.settings import WayplanSettings
from wayplan.transports.zenoh.protocol import Keys, parse_attachment
from wayplan_client.zenoh import client_config

RATE_HZ = 20.0
PERIOD_S = 1.0 / RATE_HZ
JITTER_P99_TARGET_MS = 10.0
COMMANDS_TARGET_MS = 20.0
HEARTBEAT_S = 0.25
STAGGER_S = 2.0
LONG_PATH_MAP = 1100  # office_map(1100): the corridor's ends are 49.5 m apart
LIMITS = {"max_linear_speed": 0.5, "max_angular_speed": 1.5}


# ------------------------------------------------------- commands: the cost


def commands_cost(repeat: int, size: int = LONG_PATH_MAP) -> dict[str, Any]:
    """``Engine.plan`` on a ~50 m path (office``size``) with and without commands,
    alternated."""
    engine = Engine(WayplanSettings(zenoh_enabled=False))
    engine.warmup()
    bm = maps.office_map(size)
    plain = PlanRequest.model_validate(maps.plan_request(bm))
    asked = PlanRequest.model_validate(
        maps.plan_request(bm, commands={"rate_hz": RATE_HZ, **LIMITS})
    )
    with_ms, without_ms, compute_ms = [], [], []
    result = engine.plan(asked)  # warm: the map decode path, the rollout
    for _ in range(repeat):
        t = time.perf_counter()
        engine.plan(plain)
        without_ms.append((time.perf_counter() - t) * 1000.0)
        t = time.perf_counter()
        result = engine.plan(asked)
        with_ms.append((time.perf_counter() - t) * 1000.0)
        assert result.commands is not None, result.message
        compute_ms.append(result.commands.compute_time_ms)
    commands = result.commands
    assert commands is not None
    return {
        "map": f"office{size}",
        "status": result.status.value,
        "path_m": result.length_m,
        "commands": len(commands.commands_array),
        "driven_s": commands.duration_s,
        "plan_without_ms": statistics.median(without_ms),
        "plan_with_ms": statistics.median(with_ms),
        "compute_time_ms": statistics.median(compute_ms),
        "compute_time_ms_max": max(compute_ms),
        "repeat": repeat,
    }


# ------------------------------------------------------ robots: a process

_ROBOT_CHILD = "from bench.stream_bench import robot_child; robot_child()"


def corridor_request(robot: str, length_m: float) -> dict[str, Any]:
    """A straight, empty corridor ``length_m`` long: the robot's realtime stream."""
    cells = round(length_m / 0.05)
    width, height = cells + 10, 20
    return {
        "map": {
            "kind": "occupancy_grid",
            "width": width,
            "height": height,
            "resolution": 0.05,
            "encoding": "base64",
            "data": base64.b64encode(bytes(width * height)).decode(),
        },
        "start": {"cell": [5, 10]},
        "goal": {"cell": [5 + cells, 10]},
        "request_id": f"{robot}-stream",
        "commands": {
            "rate_hz": RATE_HZ,
            "realtime": True,
            "heartbeat_timeout_s": 1.0,
            **LIMITS,
        },
    }


def robot_child() -> None:
    """One robot process (``argv[1]``: JSON with endpoint, robots, path_m, start_at,
    out): subscribe, heartbeat, publish each robot's request at its start time, record
    every command's arrival, write the arrivals and final statuses as JSON."""
    spec = json.loads(sys.argv[1])
    keys = Keys()
    robots: list[str] = spec["robots"]
    prefix: str = spec["prefix"]
    arrivals: dict[str, list[float]] = {robot: [] for robot in robots}
    finals: dict[str, dict[str, Any]] = {}
    done = threading.Event()
    lock = threading.Lock()

    def on_sample(sample: zenoh.Sample) -> None:
        now = time.monotonic()
        key = str(sample.key_expr)
        robot, suffix = key.split("/")[-2:]
        if robot not in arrivals:
            return
        if suffix == "cmd_vel":
            fields = parse_attachment(sample.attachment.to_bytes() if sample.attachment else None)
            if "seq" in fields:  # not the zero Twist of a stop
                arrivals[robot].append(now)
        elif suffix == "status":
            status = json.loads(sample.payload.to_bytes())
            if status["status"] != "ACCEPTED":
                with lock:
                    finals[robot] = status
                    if len(finals) == len(robots):
                        done.set()

    session = zenoh.open(client_config([spec["endpoint"]]))
    try:
        if not wait_for_token(session, REPLICA, 60.0):
            raise RuntimeError("no replica token")
        # One subscriber for all of this process's robots (their ids share a prefix).
        subscriber = session.declare_subscriber(f"wayplan/robot/{prefix}$*/*", on_sample)
        bodies = {robot: json.dumps(corridor_request(robot, spec["path_m"])) for robot in robots}

        def heartbeats() -> None:
            while not done.wait(HEARTBEAT_S):
                for robot in robots:
                    session.put(keys.robot_heartbeat(robot), b"")

        beating = threading.Thread(target=heartbeats, daemon=True)
        beating.start()
        for robot, at in zip(robots, spec["start_at"], strict=True):
            time.sleep(max(0.0, at - time.monotonic()))
            session.put(keys.robot_request(robot), bodies[robot])
        done.wait(spec["timeout_s"])
        subscriber.undeclare()
    finally:
        done.set()
        session.close()
    Path(spec["out"]).write_text(json.dumps({"arrivals": arrivals, "finals": finals}))


class ReplicaServer(ChildServer):
    """``wayplan serve --no-http`` on a free loopback endpoint, ready once its token shows."""

    def __init__(self, log: Path, plan_nice: int | None = None) -> None:
        self.endpoint = free_endpoint()
        self.log = log
        env = {**zenoh_env(self.endpoint), "WAYPLAN_WORKERS": "2", "WAYPLAN_QUEUE_LENGTH": "256"}
        if plan_nice is not None:
            env["WAYPLAN_PLAN_WORKER_NICE"] = str(plan_nice)
        env["WAYPLAN_LOG_FORMAT"] = "json"
        super().__init__(["--no-http"], env, log)

    def scheduler_lateness(self) -> dict[str, float] | None:
        """The paced scheduler's lateness, from the line the replica logs as it stops."""
        for line in self.log.read_text(errors="replace").splitlines():
            if '"command_scheduler"' in line:
                fields = json.loads(line[line.index("{") :])
                return {
                    key: fields[key]
                    for key in ("fired", "late_p50_ms", "late_p99_ms", "late_max_ms")
                }
        return None

    def cpu_s(self) -> float:
        """User + system CPU seconds of the child so far (Linux /proc)."""
        fields = Path(f"/proc/{self.process.pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def plan_probe_body() -> bytes:
    return json.dumps(maps.plan_request(maps.random_map(256))).encode()


def probe_plans(session: zenoh.Session, body: bytes, count: int) -> list[float]:
    """``count`` plan queries one after another; their round trips in ms."""
    times = []
    for _ in range(count):
        t = time.perf_counter()
        reply = get_plan(session, body)
        times.append((time.perf_counter() - t) * 1000.0)
        assert reply.startswith(b'{"status":"SUCCEEDED"'), reply[:200]
    return times


def streams(
    robots: int, processes: int, path_m: float, probes: int, plan_nice: int | None = None
) -> dict[str, Any]:
    """N realtime robot streams against one replica; jitter at the receivers, plans meanwhile."""
    groups = [[f"bench-p{p}-{i}" for i in range(p, robots, processes)] for p in range(processes)]
    with TemporaryDirectory() as tmp:
        server = ReplicaServer(Path(tmp) / "replica.log", plan_nice)
        with server:
            summary = _drive_robots(server, Path(tmp), groups, path_m, probes)
        summary["service_lateness"] = server.scheduler_lateness()  # logged as it stopped
    return summary


def _drive_robots(
    server: ReplicaServer, tmp: Path, groups: list[list[str]], path_m: float, probes: int
) -> dict[str, Any]:
    everyone = sorted(robot for group in groups for robot in group)
    start_at = {robot: i * STAGGER_S / len(everyone) for i, robot in enumerate(everyone)}
    expected_s = path_m / LIMITS["max_linear_speed"] + 5.0
    session = zenoh.open(client_config([server.endpoint]))
    children: list[subprocess.Popen] = []
    try:
        if not wait_for_token(session, REPLICA, 120.0):
            raise RuntimeError("the replica did not come up in 120 s")
        body = plan_probe_body()
        probe_plans(session, body, 3)  # warm
        idle = probe_plans(session, body, probes)
        begin = time.monotonic() + 3.0  # the children's sessions are up by then
        outs = []
        for p, group in enumerate(groups):
            out = tmp / f"robots-{p}.json"
            outs.append(out)
            spec = {
                "endpoint": server.endpoint,
                "robots": group,
                "prefix": f"bench-p{p}-",
                "path_m": path_m,
                "start_at": [begin + start_at[robot] for robot in group],
                "timeout_s": expected_s + STAGGER_S + 60.0,
                "out": str(out),
            }
            children.append(
                subprocess.Popen(
                    [sys.executable, "-c", _ROBOT_CHILD, json.dumps(spec)], env=child_env()
                )
            )
        # Every stream runs from begin + STAGGER_S until about begin + path time.
        time.sleep(max(0.0, begin + STAGGER_S + 1.0 - time.monotonic()))
        cpu0, wall0 = server.cpu_s(), time.monotonic()
        loaded = probe_plans(session, body, probes)
        window_end = begin + path_m / LIMITS["max_linear_speed"] - 1.0
        time.sleep(max(0.0, window_end - time.monotonic()))
        cpu_share = (server.cpu_s() - cpu0) / max(1e-9, time.monotonic() - wall0)
        for child in children:
            if child.wait(timeout=expected_s + STAGGER_S + 120.0) != 0:
                raise RuntimeError("a robot process failed")
    finally:
        for child in children:
            if child.poll() is None:
                child.kill()
                child.wait(timeout=10)
        session.close()
    results = [json.loads(out.read_text()) for out in outs]
    return summarise(results, len(everyone), idle, loaded, cpu_share)


def summarise(
    results: list[dict[str, Any]],
    robots: int,
    idle: list[float],
    loaded: list[float],
    cpu_share: float,
) -> dict[str, Any]:
    jitter_ms: list[float] = []
    periods: list[float] = []
    received = sent = 0
    statuses: dict[str, int] = {}
    for result in results:
        for robot, times in result["arrivals"].items():
            intervals = np.diff(times)
            periods.extend(intervals.tolist())
            jitter_ms.extend((np.abs(intervals - PERIOD_S) * 1000.0).tolist())
            received += len(times)
            final = result["finals"].get(robot, {"status": "NO_FINAL_STATUS"})
            statuses[final["status"]] = statuses.get(final["status"], 0) + 1
            sent += final.get("commands_sent") or 0
    return {
        "robots": robots,
        "processes": len(results),
        "rate_hz": RATE_HZ,
        "statuses": statuses,
        "commands_received": received,
        "commands_sent": sent,
        "intervals": len(jitter_ms),
        "period_median_ms": statistics.median(periods) * 1000.0 if periods else None,
        "jitter_p50_ms": percentile(jitter_ms, 0.50) if jitter_ms else None,
        "jitter_p99_ms": percentile(jitter_ms, 0.99) if jitter_ms else None,
        "jitter_max_ms": max(jitter_ms) if jitter_ms else None,
        "plan_idle_ms": _spread(idle),
        "plan_loaded_ms": _spread(loaded),
        "service_cpu_share": cpu_share,
    }


def _spread(values: list[float]) -> dict[str, float]:
    return {
        "p50": percentile(values, 0.5),
        "p90": percentile(values, 0.9),
        "p99": percentile(values, 0.99),
        "count": len(values),
    }


# ------------------------------------------------------------------ running


def run(args: argparse.Namespace) -> dict[str, Any]:
    report: dict[str, Any] = {
        "cpus": os.cpu_count(),
        "load_average_start": os.getloadavg(),
        "commands": commands_cost(5 if args.quick else 15),
    }
    if not args.no_streams:
        path_m = args.path_m if args.path_m is not None else (4.0 if args.quick else 8.0)
        report["streams"] = streams(
            args.robots, args.processes, path_m, 10 if args.quick else 30, args.plan_nice
        )
    report["load_average_end"] = os.getloadavg()
    report["targets"] = [t.as_json() for t in targets(report)]
    return report


def targets(report: dict[str, Any]) -> list[Target]:
    cost = report["commands"]
    out = [
        Target(
            "commands for a ~50 m path at 20 Hz (compute_time_ms)",
            cost["map"],
            COMMANDS_TARGET_MS,
            (cost["compute_time_ms"], cost["compute_time_ms"]),
            unit="ms",
        )
    ]
    stream = report.get("streams")
    if stream is not None and stream["jitter_p99_ms"] is not None:
        out.append(
            Target(
                f"period jitter p99, {stream['robots']} realtime streams at 20 Hz",
                "corridor",
                JITTER_P99_TARGET_MS,
                (stream["jitter_p99_ms"], stream["jitter_p99_ms"]),
                unit="ms",
            )
        )
    return out


def print_report(report: dict[str, Any]) -> None:
    start = ", ".join(f"{x:.1f}" for x in report["load_average_start"])
    end = ", ".join(f"{x:.1f}" for x in report["load_average_end"])
    cost = report["commands"]
    print(
        f"Wayplan stream benchmark ({report['cpus']} CPUs, load average {start} at the "
        f"start, {end} at the end)\n"
    )
    print(
        f"{cost['map']}: {cost['path_m']:.1f} m path, {cost['commands']} commands "
        f"({cost['driven_s']:.1f} s driven), {cost['repeat']} alternated pairs: plan "
        f"{ms(cost['plan_without_ms'])} ms without commands, {ms(cost['plan_with_ms'])} ms "
        f"with (+{ms(cost['plan_with_ms'] - cost['plan_without_ms'])} ms); compute_time_ms "
        f"{ms(cost['compute_time_ms'])} (max {ms(cost['compute_time_ms_max'])})\n"
    )
    stream = report.get("streams")
    if stream is not None:
        table = Table(
            [Column("figure"), Column("value", right=True)],
            title=f"{stream['robots']} realtime streams at {stream['rate_hz']:g} Hz in "
            f"{stream['processes']} robot processes, one replica",
        )
        for name, value in (
            ("final statuses", json.dumps(stream["statuses"])),
            ("commands received / sent", _pair(stream, "commands_received", "commands_sent", str)),
            ("intervals measured", str(stream["intervals"])),
            ("period median ms", ms(stream["period_median_ms"])),
            ("jitter p50 ms", ms(stream["jitter_p50_ms"])),
            ("jitter p99 ms", ms(stream["jitter_p99_ms"])),
            ("jitter max ms", ms(stream["jitter_max_ms"])),
            ("plan p50 / p90 / p99 ms, idle", _three(stream["plan_idle_ms"])),
            ("plan p50 / p90 / p99 ms, while streaming", _three(stream["plan_loaded_ms"])),
            ("service CPU while streaming", f"{100 * stream['service_cpu_share']:.0f} %"),
            ("service: scheduler late p50 / p99 / max ms", _lateness(stream)),
        ):
            table.add(name, value)
        print(render_text(table))
    print()
    print(render_text(targets_table(targets(report))))


def _pair(figures: dict[str, Any], a: str, b: str, fmt: Any) -> str:
    return f"{fmt(figures[a])} / {fmt(figures[b])}"


def _lateness(stream: dict[str, Any]) -> str:
    late = stream.get("service_lateness")
    if not late:
        return "-"
    return " / ".join(f"{late[k]:.1f}" for k in ("late_p50_ms", "late_p99_ms", "late_max_ms"))


def _three(figures: dict[str, float]) -> str:
    return " / ".join(ms(figures[q]) for q in ("p50", "p90", "p99"))


def _flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--robots", type=int, default=200, help="concurrent streams (200)")
    parser.add_argument("--processes", type=int, default=4, help="robot processes (4)")
    parser.add_argument(
        "--path-m", type=float, default=None, help="each robot's corridor (8 m; 4 m --quick)"
    )
    parser.add_argument("--no-streams", action="store_true", help="only the commands' cost")
    parser.add_argument(
        "--plan-nice", type=int, default=None, help="the replica's WAYPLAN_PLAN_WORKER_NICE"
    )


def main(argv: list[str] | None = None) -> int:
    return run_cli(argv, "python -m bench stream", __doc__, run, print_report, _flags)


if __name__ == "__main__":
    sys.exit(main())
