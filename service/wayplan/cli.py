"""The ``wayplan`` command: plan from files, list planners, run the service."""

from __future__ import annotations

import argparse
import gc
import json
import os
import sys
from typing import Any

from pydantic import ValidationError

from wayplan import __version__
from wayplan.errors import PlanStatus, RequestError


def _pair(text: str, kind: type) -> tuple:
    parts = text.split(",")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected X,Y, got {text!r}")
    try:
        return kind(parts[0]), kind(parts[1])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected two numbers X,Y, got {text!r}") from None


def _pose(text: str) -> tuple[float, ...]:
    """``X,Y`` or ``X,Y,YAW`` (metres, radians)."""
    parts = text.split(",")
    if len(parts) not in (2, 3):
        raise argparse.ArgumentTypeError(f"expected X,Y or X,Y,YAW, got {text!r}")
    try:
        return tuple(float(part) for part in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers X,Y[,YAW], got {text!r}") from None


def _option(text: str) -> tuple[str, Any]:
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value  # a bare word such as octile or no_corner_cutting


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="wayplan", description=__doc__)
    parser.add_argument("--version", action="version", version=f"wayplan {__version__}")
    commands = parser.add_subparsers(dest="command", required=True)

    plan = commands.add_parser("plan", help="plan a path on a map file")
    plan.add_argument(
        "--map",
        required=True,
        metavar="FILE|builtin:NAME",
        help="map_server YAML, Moving AI .map, PGM/PNG image, map JSON (a wire map spec or "
        "a nav_msgs/OccupancyGrid message), or a builtin map (builtin:demo, builtin:maze)",
    )
    plan.add_argument(
        "--start", type=_pose, metavar="X,Y[,YAW]", help="start in metres (map frame)"
    )
    plan.add_argument(
        "--goal",
        type=_pose,
        metavar="X,Y[,YAW]",
        help="goal in metres (map frame); YAW (radians) is the last pose's heading",
    )
    plan.add_argument("--start-cell", type=lambda t: _pair(t, int), metavar="X,Y")
    plan.add_argument("--goal-cell", type=lambda t: _pair(t, int), metavar="X,Y")
    plan.add_argument("--planner", default="astar")
    plan.add_argument(
        "--option",
        type=_option,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="planner option (repeatable)",
    )
    plan.add_argument("--deadline-ms", type=float)
    plan.add_argument("--max-expansions", type=int, metavar="N", help="expansion budget")
    plan.add_argument(
        "--cost-scale",
        type=float,
        default=1.0,
        metavar="S",
        help="weight of cell costs: a step into cost c costs length * (1 + S*c/252)",
    )
    plan.add_argument("--tolerance", type=float, default=0.0, metavar="M")
    plan.add_argument("--radius", type=float, default=0.0, metavar="M", help="robot radius")
    plan.add_argument("--allow-unknown", action="store_true")
    plan.add_argument("--json", action="store_true", help="print the result model as JSON")
    plan.add_argument(
        "--png", metavar="FILE", help="also draw the plan (map, path, start, goal) into a PNG"
    )

    commands.add_parser("planners", help="list planners with their options")

    # Listed for --help; main() hands its arguments to wayplan_sim, which parses them.
    commands.add_parser(
        "sim",
        help="a simulated robot driven by the service (wayplan sim --help)",
        add_help=False,
    )

    serve = commands.add_parser("serve", help="run the HTTP and Zenoh service")
    serve.add_argument("--host")
    serve.add_argument("--port", type=int)
    serve.add_argument("--no-zenoh", action="store_true", help="HTTP only")
    serve.add_argument(
        "--no-http",
        action="store_true",
        help="Zenoh only (a replica process; WAYPLAN_ZENOH_* configure it)",
    )
    return parser


class _UsageError(Exception):
    pass


def _point(args: argparse.Namespace, which: str) -> dict:
    world, cell = getattr(args, which), getattr(args, f"{which}_cell")
    if (world is None) == (cell is None):
        raise _UsageError(f"give exactly one of --{which} or --{which}-cell")
    if cell is not None:
        return {"cell": list(cell)}
    return dict(zip(("x", "y", "yaw"), world, strict=False))


_BUILTIN = "builtin:"


def map_spec(text: str) -> Any:
    """``--map``'s value as a wire map spec (``wayplan sim`` reads maps this way too)."""
    if text.startswith(_BUILTIN):
        return {"kind": "builtin", "name": text[len(_BUILTIN) :]}
    from wayplan.maps.files import load_map_file

    return load_map_file(text)


def _plan(args: argparse.Namespace) -> int:
    # Start-up (numba's typing registries, pydantic's validators) creates a million
    # long-lived objects; in a process that plans once, the cycle collector walking them
    # is wasted work: ~0.1 s during the imports and ~0.2 s in the collection at exit.
    # So it is off for the one plan (its kernels allocate no Python objects), and what
    # exists afterwards is frozen, out of reach of the collection at exit.
    gc.disable()
    # Nothing in a plan calls BLAS; numpy's and scipy's OpenBLAS would each start a pool
    # of worker threads at import (~0.1 s of start-up on 2 cores). A user's value stands.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from wayplan.startup import kernels_loaded_without_compiler

    try:
        with kernels_loaded_without_compiler():
            return _plan_once(args)
    finally:
        gc.freeze()
        gc.enable()


def _plan_once(args: argparse.Namespace) -> int:
    # Only what planning needs: the HTTP and Zenoh stacks stay unimported (start-up time).
    from wayplan.engine import Engine
    from wayplan.models import PlanRequest
    from wayplan.settings import WayplanSettings

    engine = Engine(WayplanSettings())
    try:
        request = PlanRequest.model_validate(
            {
                "map": map_spec(args.map),
                "start": _point(args, "start"),
                "goal": _point(args, "goal"),
                "planner": args.planner,
                "options": dict(args.option),
                "robot": {"radius": args.radius},
                "tolerance": args.tolerance,
                "allow_unknown": args.allow_unknown,
                "cost_scale": args.cost_scale,
                "deadline_ms": args.deadline_ms,
                "max_expansions": args.max_expansions,
            }
        )
        engine.warm_up_for(request)  # before the clock: the time shown is planning alone
        outcome = engine.plan_outcome(request)
        result = outcome.result
        if args.png:
            _write_picture(outcome, args.png)
    except _UsageError as exc:
        print(f"wayplan plan: {exc}", file=sys.stderr)
        return 2
    except ValidationError as exc:
        print(f"wayplan plan: invalid request:\n{exc}", file=sys.stderr)
        return 2
    except RequestError as exc:
        print(
            f"wayplan plan: {exc.code}: {exc.message}{_describe_details(exc.details)}",
            file=sys.stderr,
        )
        return 2
    if args.json:
        print(result.model_dump_json(indent=2))
    else:
        print(_summary(result))
    return 0 if result.status == PlanStatus.SUCCEEDED else 1


def _write_picture(outcome: Any, path: str) -> None:
    from wayplan.render import plan_png

    try:
        with open(path, "wb") as out:
            out.write(plan_png(outcome))
    except OSError as exc:
        raise _UsageError(f"cannot write {path}: {exc.strerror or exc}") from None


# Turning points shown in the summary; --json has every pose.
SHOWN_TURNS = 10


def _summary(result: Any) -> str:
    """The result for a reader: status, cost, the path as its first, turning and last
    poses, and the planning time (kernels were loaded before the clock started)."""
    lines = [f"status:   {result.status}"]
    if result.message:
        lines.append(f"message:  {result.message}")
    if result.cost is not None:  # a path: found, or partial (LOCAL_MINIMUM)
        lines.append(f"cost:     {result.cost:.6g}")
        if result.length_m is not None:
            lines.append(f"length:   {result.length_m:.3f} m")
        lines.extend(_path_lines(result.path))
    lines.append(f"expanded: {result.expanded}")
    lines.append(f"time:     {result.planning_time_ms:.2f} ms (planning, kernels loaded)")
    return "\n".join(lines)


def _path_lines(path: Any) -> list[str]:

    poses, cells = path.poses, getattr(path, "cells", ())
    if not poses:
        return ["poses:    0"]
    turns = turning_points(path.poses_array[:, :2])
    lines = [f"poses:    {len(poses)} ({turns.size} turning points)"]

    def line(label: str, i: int) -> str:
        pose = poses[i]
        where = f"  cell {list(cells[i])}" if i < len(cells) else ""
        return f"  {label:<8}{i:>6}  x {pose.x:9.3f}  y {pose.y:9.3f}  yaw {pose.yaw:6.3f}{where}"

    lines.append(line("first", 0))
    lines.extend(line("turn", int(i)) for i in turns[:SHOWN_TURNS])
    if turns.size > SHOWN_TURNS:
        lines.append(
            f"  ... {turns.size - SHOWN_TURNS} more turning points (--json lists every pose)"
        )
    if len(poses) > 1:
        lines.append(line("last", len(poses) - 1))
    return lines


def turning_points(xy: Any) -> Any:
    """Indices of the interior points of a polyline where its heading changes."""
    import numpy as np

    if len(xy) < 3:
        return np.zeros(0, dtype=np.int64)
    steps = np.diff(xy, axis=0)
    heading = np.arctan2(steps[:, 1], steps[:, 0])
    change = np.angle(np.exp(1j * np.diff(heading)))
    return np.flatnonzero(np.abs(change) > 1e-9) + 1


def _describe_details(details: Any) -> str:
    """Field-level reasons (``[{"loc", "msg"}, ...]``) as indented lines."""
    if not isinstance(details, list):
        return ""
    lines = [
        f"\n  {'.'.join(map(str, item.get('loc', [])))}: {item.get('msg', '')}"
        for item in details
        if isinstance(item, dict)
    ]
    return "".join(lines)


def _planners() -> int:
    from wayplan.engine import Engine
    from wayplan.settings import WayplanSettings

    for info in Engine(WayplanSettings()).planners():
        print(f"{info.name}  [{', '.join(info.map_kinds)}]")
        print(f"    {info.description}")
        for name, prop in info.options_schema.get("properties", {}).items():
            default = prop.get("default")
            choices = _choices(info.options_schema, prop)
            bounds = "".join(
                f" {sym}{prop[key]}"
                for key, sym in (("minimum", ">="), ("maximum", "<="), ("exclusiveMinimum", ">"))
                if key in prop
            )
            print(f"    --option {name}={default}{choices}{bounds}")
    return 0


def _choices(schema: dict, prop: dict) -> str:
    ref = prop.get("$ref") or next((p.get("$ref") for p in prop.get("allOf", [])), None)
    values = prop.get("enum")
    if ref:
        values = schema.get("$defs", {}).get(ref.rsplit("/", 1)[-1], {}).get("enum")
    return f"  (one of {', '.join(map(str, values))})" if values else ""


def _serve(args: argparse.Namespace) -> int:
    from wayplan.server import PortUnavailable, check_zenoh_ports, serve
    from wayplan.settings import WayplanSettings
    from wayplan.workers import favour_waiting_threads, keep_freed_memory

    keep_freed_memory()  # before the first allocation worth keeping
    favour_waiting_threads()

    overrides: dict[str, Any] = {}
    if args.host:
        overrides["host"] = args.host
    if args.port is not None:
        overrides["port"] = args.port
    if args.no_zenoh:
        overrides["zenoh_enabled"] = False
    if args.no_http:
        if args.no_zenoh:
            raise SystemExit("wayplan serve: --no-http and --no-zenoh leave nothing to serve")
        from wayplan.transports.zenoh import run_zenoh_service

        settings = WayplanSettings(**overrides)
        try:
            check_zenoh_ports(settings)
        except PortUnavailable as exc:
            print(f"wayplan serve: {exc}", file=sys.stderr)
            return 1
        run_zenoh_service(settings)
        return 0
    try:
        serve(WayplanSettings(**overrides))
    except PortUnavailable as exc:
        print(f"wayplan serve: {exc}", file=sys.stderr)
        return 1
    return 0


_COORDINATE_FLAGS = ("--start", "--goal", "--start-cell", "--goal-cell")


def _glue_negative_coordinates(argv: list[str]) -> list[str]:
    """``--start -2,-0.5`` would read as an unknown option to argparse; glue it into
    ``--start=-2,-0.5`` so map-frame coordinates can be negative."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        if argv[i] in _COORDINATE_FLAGS and i + 1 < len(argv) and argv[i + 1].startswith("-"):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out


def main(argv: list[str] | None = None) -> int:
    """``argv`` None: the process's own command line (the ``wayplan`` command), and the
    process ends as soon as a plan is written (``_end_process``)."""
    whole_process = argv is None
    argv = sys.argv[1:] if argv is None else argv
    try:
        if argv[:1] == ["sim"]:
            # Imported only here: plan, planners and serve never load the simulator.
            from wayplan_sim.cli import main as sim_main

            return sim_main(argv[1:])
        args = _parser().parse_args(_glue_negative_coordinates(argv))
        if args.command == "plan":
            code = _plan(args)
            if whole_process:
                _end_process(code)
            return code
        if args.command == "planners":
            code = _planners()
            sys.stdout.flush()  # a closed pipe is met here, not in the flush at exit
            return code
        return _serve(args)
    except KeyboardInterrupt:  # Ctrl-C before the service took over its signals
        print("wayplan: interrupted", file=sys.stderr)
        return 130  # 128 + SIGINT
    except BrokenPipeError:
        # The reader went away (``wayplan planners | head``): stop quietly, as Unix tools
        # do. Point stdout at devnull so the interpreter's final flush does not fail too.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, what a shell reports for a killed writer


def _end_process(code: int) -> None:
    """Run the exit handlers, flush the output and end the process without tearing the
    interpreter down: after a plan that is freeing what start-up built (numba's typing
    tables, the kernels' JIT memory, a thousand modules), ~40 ms that save nothing. No
    thread is left running and every file is closed by now. A flush to a closed pipe
    raises BrokenPipeError here, which ``main`` handles as before."""
    import atexit

    atexit._run_exitfuncs()  # logging's flush, numba's shutdown flags, finalizers
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    sys.exit(main())
