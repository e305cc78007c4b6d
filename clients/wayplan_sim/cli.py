"""``wayplan sim``: a simulated robot that drives itself through the service.

A unicycle with velocity and acceleration limits on a map, with a ray-cast LaserScan,
driven by the service over HTTP or Zenoh in one of the modes of
:mod:`wayplan_sim.mission`. It shows its progress on stderr, prints the outcome on
stdout and exits 0 only when it reached the goal (1: it did not; 2: the command or its
request could not be run).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from collections.abc import Iterator
from functools import partial
from typing import Any, NoReturn

from wayplan_sim.mission import MODES

PROG = "wayplan sim"
DESCRIPTION = """\
A simulated robot (a unicycle with speed and acceleration limits, a ray-cast LaserScan)
that drives itself to its goal through the service, over HTTP or Zenoh.

modes:
  potential_field, bug1, bug2, tangent_bug
          a step request with the scan every control period (--rate)
  follow  plan once (--planner), then step the follow avoider along the path
  stream  plan once with commands, and drive on the velocity commands

It shows its progress on stderr, prints how it ended on stdout, and exits 0 when it
reached the goal, 1 when it did not, 2 for a bad argument or a refused request."""
DEFAULT_URL = "http://127.0.0.1:8000"
DEFAULT_ZENOH = "tcp/127.0.0.1:7447"


class _Parser(argparse.ArgumentParser):
    """A bad argument is one line on stderr and exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{PROG}: {message} (see {PROG} --help)\n")


def _number(kind: type, low: float, high: float) -> Any:
    def parse(text: str) -> Any:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must be in [{low:g}, {high:g}], got {text}")
        return value

    return parse


def parser() -> argparse.ArgumentParser:
    from wayplan.cli import _pose

    p = _Parser(
        prog=PROG, description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument(
        "--map",
        required=True,
        metavar="FILE|builtin:NAME",
        help="any map 'wayplan plan' takes: map_server YAML, Moving AI .map, PGM/PNG, "
        "map JSON, builtin:NAME",
    )
    p.add_argument("--start", required=True, type=_pose, metavar="X,Y[,YAW]", help="m, rad")
    p.add_argument(
        "--goal",
        required=True,
        type=_pose,
        metavar="X,Y[,YAW]",
        help="m; YAW (rad): the heading to turn to at the goal (follow, stream)",
    )
    p.add_argument("--mode", required=True, choices=MODES)
    p.add_argument("--transport", choices=("http", "zenoh"), default="http")
    p.add_argument("--url", default=DEFAULT_URL, help=f"HTTP service (default {DEFAULT_URL})")
    p.add_argument(
        "--connect",
        default=DEFAULT_ZENOH,
        metavar="ENDPOINT[,ENDPOINT]",
        help=f"Zenoh endpoints to connect to (default {DEFAULT_ZENOH})",
    )
    p.add_argument(
        "--robot-id",
        default="sim",
        help="the robot's name on the Zenoh robot channel, wayplan/robot/<id>/ (for the "
        "service-side command stream of stream mode)",
    )
    p.add_argument(
        "--rate",
        type=_number(float, 1.0, 50.0),
        default=10.0,
        metavar="HZ",
        help="control rate: steps, or streamed commands (default 10)",
    )
    p.add_argument("--radius", type=_number(float, 0.0, 10.0), default=0.15, metavar="M")
    p.add_argument(
        "--plan-radius",
        type=_number(float, 0.0, 10.0),
        metavar="M",
        help="the planner's inflation (follow, stream); default: --radius plus one cell",
    )
    p.add_argument("--max-speed", type=_number(float, 0.01, 10.0), default=0.5, metavar="M/S")
    p.add_argument("--max-turn", type=_number(float, 0.01, 20.0), default=1.5, metavar="RAD/S")
    p.add_argument("--max-accel", type=_number(float, 0.01, 100.0), default=1.0, metavar="M/S2")
    p.add_argument(
        "--max-turn-accel", type=_number(float, 0.01, 100.0), default=3.0, metavar="RAD/S2"
    )
    p.add_argument("--goal-tolerance", type=_number(float, 0.01, 10.0), default=0.1, metavar="M")
    p.add_argument("--planner", default="astar", help="the planner of follow and stream")
    p.add_argument(
        "--max-time",
        type=_number(float, 0.1, 1800.0),
        default=120.0,
        metavar="S",
        help="simulated seconds before giving up (default 120)",
    )
    p.add_argument(
        "--speedup",
        type=_number(float, 0.0, 1000.0),
        default=1.0,
        metavar="X",
        help="run X times faster than real time; 0: as fast as the service answers",
    )
    p.add_argument("--timeout", type=_number(float, 0.1, 600.0), default=30.0, metavar="S")
    p.add_argument("--png", metavar="FILE", help="write the map, the plan and the drive")
    p.add_argument("--gif", metavar="FILE", help="write an animation of the drive")
    p.add_argument("--record", metavar="FILE", help="write every pose and command as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    return p


class _Failed(Exception):
    """A usage or request problem: one line, exit 2."""


class _Unreachable(Exception):
    """The service could not be reached: one line, exit 1."""


def _mission(args: argparse.Namespace) -> Any:
    from pydantic import TypeAdapter, ValidationError

    from wayplan import maps
    from wayplan.cli import map_spec
    from wayplan.errors import RequestError
    from wayplan.grid import Grid
    from wayplan.kinematics import Limits
    from wayplan.models import MapSpec
    from wayplan.settings import WayplanSettings
    from wayplan_sim.drive import Robot
    from wayplan_sim.mission import Mission

    try:
        spec = TypeAdapter(MapSpec).validate_python(map_spec(args.map))
        world = maps.decode_map(spec, max_cells=WayplanSettings.model_fields["max_cells"].default)
    except RequestError as exc:
        raise _Failed(f"{exc.code}: {exc.message}") from None
    except ValidationError as exc:
        raise _Failed(f"invalid map: {exc.errors()[0]['msg']}") from None
    if not isinstance(world, Grid):
        raise _Failed("the simulated robot needs a grid map, not a graph")
    start = (*args.start[:2], args.start[2] if len(args.start) == 3 else 0.0)
    limits = Limits(
        args.max_speed, args.max_turn, args.max_accel, args.max_turn_accel, min_linear_speed=0.0
    )
    return Mission(
        grid=world,
        map_spec=spec.model_dump(mode="json", exclude_none=True),
        start=start,
        goal=tuple(args.goal),
        mode=args.mode,
        robot=Robot(args.radius, limits),
        rate_hz=args.rate,
        max_time_s=args.max_time,
        speedup=args.speedup,
        planner=args.planner,
        plan_radius=args.plan_radius,
        goal_tolerance=args.goal_tolerance,
    )


@contextlib.contextmanager
def _client(args: argparse.Namespace) -> Iterator[Any]:
    """An HTTP or Zenoh client that has seen the service."""
    if args.transport == "http":
        from wayplan_client import HttpClient, WayplanError

        with HttpClient(args.url, timeout_s=args.timeout) as client:
            try:
                client.avoiders()
            except WayplanError as exc:
                raise _Unreachable(f"no service at {args.url}: {exc.message}") from None
            yield client
        return
    from wayplan_client import ZenohClient

    with ZenohClient(args.connect, timeout_s=args.timeout) as client:
        if not client.wait_for_replicas(1, min(args.timeout, 10.0)):
            raise _Unreachable(f"no Zenoh replica answers through {args.connect}")
        yield client


def command_stream(args: argparse.Namespace, client: Any) -> Any:
    """The stream mode's commands for this transport, streamed by the service: over
    HTTP ``client.plan_events`` (``POST /v1/plan/stream``), over Zenoh the robot
    channel of ``args.robot_id`` (``path``, then ``cmd_vel``) through ``client.drive``."""
    from wayplan_sim.stream import http_item, service_stream, zenoh_item

    if args.transport == "zenoh":
        return service_stream(partial(client.drive, args.robot_id), zenoh_item, args.speedup)
    return service_stream(client.plan_events, http_item, args.speedup)


def _outcome_text(args: argparse.Namespace, mission: Any, outcome: Any) -> str:
    import math

    straight = math.dist(mission.start[:2], mission.goal[:2])
    head = "reached" if outcome.reached else "failed"
    return "\n".join(
        [
            f"{head:<9} {outcome.reason}",
            f"mode      {args.mode} over {args.transport} at {args.rate:g} Hz",
            f"time      {outcome.sim_time_s:.1f} s simulated, {outcome.wall_time_s:.1f} s wall",
            f"distance  {outcome.distance_m:.2f} m driven (straight line {straight:.2f} m)",
            f"commands  {len(outcome.commands)} received",
        ]
    )


def _write(path: str, data: bytes) -> None:
    try:
        with open(path, "wb") as out:
            out.write(data)
    except OSError as exc:
        raise _Failed(f"cannot write {path}: {exc.strerror or exc}") from None


def _write_outputs(args: argparse.Namespace, mission: Any, outcome: Any) -> None:
    import numpy as np

    if args.record:
        _write(args.record, json.dumps(outcome.record()).encode())
    if args.png or args.gif:
        from wayplan_sim.picture import drive_gif, drive_png

        picture = {
            "planned": outcome.planned,
            "start": mission.start,
            "goal": mission.goal,
            "radius": mission.robot.radius,
        }
        poses = np.asarray(outcome.poses)
        if args.png:
            _write(args.png, drive_png(mission.grid, poses, **picture))
        if args.gif:
            _write(args.gif, drive_gif(mission.grid, poses, **picture))


def run(args: argparse.Namespace) -> int:
    from wayplan_client import WayplanError
    from wayplan_sim.mission import StartCollides, run_mission
    from wayplan_sim.progress import ProgressLine

    mission = _mission(args)
    with _client(args) as client:
        watch = None if args.quiet else ProgressLine(sys.stderr, args.mode)
        try:
            outcome = run_mission(
                mission,
                step=client.step,
                plan=client.plan,
                stream=command_stream(args, client),
                watch=watch,
            )
        except StartCollides as exc:
            raise _Failed(str(exc)) from None
        except WayplanError as exc:
            status = exc.http_status
            if (status is not None and 400 <= status < 500) or exc.code.startswith("INVALID"):
                raise _Failed(f"the service refused a request: {exc.code}: {exc.message}") from None
            raise _Unreachable(f"the service failed: {exc.code}: {exc.message}") from None
        finally:
            if watch is not None:
                watch.close()
    print(_outcome_text(args, mission, outcome))
    _write_outputs(args, mission, outcome)
    return 0 if outcome.reached else 1


def main(argv: list[str]) -> int:
    from wayplan.cli import _glue_negative_coordinates

    args = parser().parse_args(_glue_negative_coordinates(argv))
    try:
        return run(args)
    except _Failed as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return 2
    except _Unreachable as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130


__all__ = ["command_stream", "main", "parser", "run"]
