"""The engine: one validated request model in, one result model out.

Every transport (CLI, HTTP, Zenoh) calls this and nothing else. It resolves the
map and the endpoints, checks them (Nav2's planner server does the same before
calling a plugin), runs the planner under a termination rule, and turns typed
failures into result statuses.
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from wayplan import maps, paths, replies
from wayplan.avoiders.state import StateSigner
from wayplan.errors import (
    GoalOutsideMap,
    InvalidRequest,
    PlanningFailure,
    PlanStatus,
    ReplyTooLarge,
    StartOutsideMap,
)
from wayplan.graph import Graph
from wayplan.grid import Grid, clamp_cell
from wayplan.kernels.poses import cell_centres, finish_poses
from wayplan.models import (
    MAX_COMMAND_TICKS,
    AvoiderInfo,
    BuiltinMap,
    BuiltinMapInfo,
    CellPoint,
    CommandSequence,
    DistanceField,
    KernelState,
    MapSpec,
    NavPath,
    NodePoint,
    PathModel,
    PlannerInfo,
    PlanRequest,
    PlanResult,
    Point,
    StepRequest,
    StepResult,
    TimedPose,
    Twist,
    ValidatePathRequest,
    ValidatePathResult,
    Vector3,
    WorldPoint,
)
from wayplan.planners import registry
from wayplan.planners.base import GraphProblem, GridProblem, PlannerOutput, Problem, Termination
from wayplan.planners.grid_problem import Endpoint, GridRules, grid_problem
from wayplan.planners.grid_problem import nearest_traversable as nearest_traversable
from wayplan.settings import WayplanSettings
from wayplan.wire import POSE_DECIMALS, downsample_field, on_pose_grid

ProgressFn = Callable[[int], None]

log = logging.getLogger("wayplan.engine")


@dataclass(frozen=True, slots=True)
class PlanOutcome:
    """A result with what it was made from. ``problem`` is None when the plan failed
    before start and goal were resolved (START_OUTSIDE_MAP, ...); ``output`` is None
    when no planner output exists (any failure)."""

    result: PlanResult
    world: Grid | Graph  # the map as decoded, before inflation
    problem: Problem | None
    output: PlannerOutput | None

    @property
    def grid(self) -> Grid | None:
        """The grid the planner searched (inflated by the robot radius), or the decoded
        grid when the plan stopped before that; None on a graph."""
        if isinstance(self.problem, GridProblem):
            return self.problem.grid
        return self.world if isinstance(self.world, Grid) else None


class Engine:
    """Stateless apart from its settings: safe to call from many threads at once."""

    def __init__(self, settings: WayplanSettings) -> None:
        self.settings = settings
        if settings.state_key is not None:
            self.states = StateSigner(settings.state_key.get_secret_value().encode())
        else:
            self.states = StateSigner.random()
            log.info(
                "WAYPLAN_STATE_KEY is not set: step state tokens are signed with a key of "
                "this process only, so consecutive steps of a robot must come here"
            )

    # ------------------------------------------------------------ catalogue

    def planners(self) -> list[PlannerInfo]:
        return [
            PlannerInfo(
                name=spec.name,
                description=spec.description,
                map_kinds=sorted(spec.map_kinds),
                options_schema=spec.options.model_json_schema(),
            )
            for spec in registry.all_planners()
        ]

    def builtin_maps(self) -> list[BuiltinMapInfo]:
        return maps.builtin_maps()

    def avoiders(self) -> list[AvoiderInfo]:
        from wayplan.avoiders import registry as avoider_registry

        return [
            AvoiderInfo(
                name=spec.name,
                description=spec.description,
                modes=list(spec.modes),
                options_schema=spec.options.model_json_schema(),
            )
            for spec in avoider_registry.all_avoiders()
        ]

    # ----------------------------------------------------------------- step

    def step(self, request: StepRequest) -> StepResult:
        """One control step of an online avoider. The avoider's memory comes in and goes
        out in the signed ``state``; the command is kept within the robot's speed limits
        and, from the current velocity, within its accelerations over ``dt``."""
        # The online stack loads with the first step: a process that only plans (the
        # CLI) does not pay for it.
        from wayplan.avoiders import registry as avoider_registry
        from wayplan.avoiders.base import StepInput
        from wayplan.kinematics import Limits, limit_command
        from wayplan.kinematics import Twist as Velocity2D
        from wayplan.scans import read_scan

        started = time.perf_counter()
        spec = avoider_registry.get(request.avoider)
        options = spec.parse_options(request.options)
        memory, last_command = (
            self.states.open(request.state, spec.name) if request.state else ({}, (0.0, 0.0))
        )
        robot = request.robot
        # No reverse: a robot must not back into what its forward-facing scanner cannot see.
        limits = Limits(
            robot.max_linear_speed,
            robot.max_angular_speed,
            robot.max_linear_accel,
            robot.max_angular_accel,
            min_linear_speed=0.0,
        )
        current = (
            (request.velocity.linear, request.velocity.angular)
            if request.velocity is not None
            else last_command
        )
        pose, goal = request.pose, request.goal
        step_input = StepInput(
            pose.x,
            pose.y,
            pose.yaw,
            goal.x,
            goal.y,
            goal.yaw,
            read_scan(request.scan),
            robot.radius,
            limits,
            current[0],
            current[1],
            request.dt,
            path=_step_path(request),
            min_linear_speed=robot.min_linear_speed,
        )
        out = spec.step(step_input, options, memory)
        command = limit_command(
            Velocity2D(out.linear, out.angular), Velocity2D(*current), limits, request.dt
        )
        linear, angular = command.linear, command.angular
        return StepResult(
            status=out.status,
            avoider=spec.name,
            command=Twist(linear=Vector3(x=linear), angular=Vector3(z=angular)),
            mode=out.mode,
            events=out.events,
            state=self.states.sign(spec.name, out.state, (linear, angular)),
            distance_to_goal=step_input.distance_to_goal,
            step_time_ms=(time.perf_counter() - started) * 1000.0,
            message=out.message,
            request_id=request.request_id,
        )

    # ----------------------------------------------------------------- plan

    def plan(
        self,
        request: PlanRequest,
        *,
        cancel: threading.Event | None = None,
        on_progress: ProgressFn | None = None,
        notes: dict[str, Any] | None = None,
    ) -> PlanResult:
        """``notes``, if given, receives facts for the caller's log line (map size, map
        decode time) as soon as they are known, so they are logged even on an error."""
        return self.plan_outcome(
            request, cancel=cancel, on_progress=on_progress, notes=notes
        ).result

    def plan_outcome(
        self,
        request: PlanRequest,
        *,
        cancel: threading.Event | None = None,
        on_progress: ProgressFn | None = None,
        notes: dict[str, Any] | None = None,
    ) -> PlanOutcome:
        """``plan``, also returning what the result was made from (the decoded map, the
        problem, the planner's output) for a caller that draws it (``wayplan.render``)."""
        started = time.perf_counter()
        spec = registry.get(request.planner)
        options = spec.parse_options(request.options)
        termination = Termination.after(
            self._deadline_ms(request),
            min(
                request.max_expansions or self.settings.max_expansions, self.settings.max_expansions
            ),
            cancel=cancel,
            on_progress=on_progress,
        )
        result = PlanResult(
            status=PlanStatus.SUCCEEDED, planner=spec.name, request_id=request.request_id
        )
        problem: Problem | None = None
        output: PlannerOutput | None = None
        try:
            # The deadline covers the whole request: checked after each stage, not only
            # inside the search.
            world = self._decode(request.map, notes)
            termination.check("decoding the map")
            kind = "graph" if isinstance(world, Graph) else "grid"
            if kind not in spec.map_kinds:
                raise InvalidRequest(
                    f"planner '{spec.name}' does not accept {kind} maps "
                    f"(accepts: {', '.join(sorted(spec.map_kinds))})",
                    {"loc": ["planner"]},
                )
            if kind == "graph" and (
                request.smoothing != "none" or request.max_segment_m is not None
            ):
                raise InvalidRequest(
                    "smoothing and max_segment_m apply to grid maps", {"loc": ["smoothing"]}
                )
            if kind == "graph" and request.commands is not None:
                raise InvalidRequest("commands apply to grid maps", {"loc": ["commands"]})
            problem = (
                self._graph_problem(world, request)
                if isinstance(world, Graph)
                else self._grid_problem(world, request, termination, body=spec.capabilities.body)
            )
            termination.check("building the problem")
            if isinstance(problem, GridProblem):
                result.start_cell, result.goal_cell = problem.start, problem.goal
            output = spec.solve(problem, options, termination)
            # Before the path: the reply's size bound counts the annotations too.
            result.annotations = output.annotations
            self._fill_path(result, problem, output, request)
            # An outcome that still has a path (LOCAL_MINIMUM: the partial path).
            result.status, result.message = output.status, output.message
            if request.commands is not None and result.status is PlanStatus.SUCCEEDED:
                assert isinstance(problem, GridProblem)
                self._fill_commands(result, problem, request, termination)
        except PlanningFailure as failure:
            result.status = failure.status
            result.message = failure.message
            result.expanded = failure.expanded
            result.annotations = failure.annotations
        result.planning_time_ms = (time.perf_counter() - started) * 1000.0
        return PlanOutcome(result, world, problem, output)

    def _decode(self, spec: MapSpec, notes: dict[str, Any] | None) -> Grid | Graph:
        started = time.perf_counter()
        world = maps.decode_map(
            spec,
            max_cells=self.settings.max_cells,
            max_graph_elements=self.settings.max_graph_elements,
        )
        if notes is not None:
            notes["map_kind"] = spec.kind
            notes["map_cells"] = world.nodes if isinstance(world, Graph) else world.cost.size
            notes["decode_ms"] = round((time.perf_counter() - started) * 1000.0, 3)
        return world

    def _deadline_ms(self, request: PlanRequest) -> float:
        deadline = request.deadline_ms or self.settings.default_deadline_ms
        if deadline > self.settings.max_deadline_ms:
            raise InvalidRequest(
                f"deadline_ms {deadline:g} exceeds the limit of {self.settings.max_deadline_ms:g}",
                {"loc": ["deadline_ms"], "max": self.settings.max_deadline_ms},
            )
        return deadline

    # -------------------------------------------------------------- problems

    def _grid_problem(
        self,
        grid: Grid,
        request: PlanRequest,
        termination: Termination | None = None,
        *,
        body: bool = False,
    ) -> GridProblem:
        """The shared grid step (``planners.grid_problem``); ``body``: the planner checks
        the robot's body itself, so the map is not inflated."""
        robot = request.robot
        rules = GridRules(
            radius=robot.radius,
            allow_unknown=request.allow_unknown,
            tolerance=request.tolerance,
            cost_scale=request.cost_scale,
            body=body,
            footprint=robot.footprint_array,
        )
        check = None if termination is None else lambda: termination.check("inflating the map")
        return grid_problem(
            grid,
            _endpoint(request.start, "start"),
            _endpoint(request.goal, "goal"),
            rules,
            check=check,
        )

    def _graph_problem(self, graph: Graph, request: PlanRequest) -> GraphProblem:
        def node(point: Point, which: str) -> int:
            if isinstance(point, NodePoint):
                index = graph.index_of(point.node)
                if index is None:
                    failure = StartOutsideMap if which == "start" else GoalOutsideMap
                    raise failure(f"{which} node {point.node!r} is not in the graph")
                return index
            if isinstance(point, WorldPoint) and graph.has_positions:
                return int(np.argmin(np.hypot(graph.xy[:, 0] - point.x, graph.xy[:, 1] - point.y)))
            raise InvalidRequest(
                f"{which}: a graph needs {{'node': id}} (or x/y when every node has a position)",
                {"loc": [which]},
            )

        return GraphProblem(graph, node(request.start, "start"), node(request.goal, "goal"))

    # ---------------------------------------------------------------- result

    def _fill_path(
        self, result: PlanResult, problem: Problem, output: PlannerOutput, request: PlanRequest
    ) -> None:
        """The path from arrays (no per-pose Python objects), refused with
        ReplyTooLarge when its reply would exceed ``max_reply_bytes``."""
        result.expanded = output.expanded
        if isinstance(problem, GraphProblem):
            self._fill_graph_path(result, problem, output, request)
        else:
            self._fill_grid_path(result, problem, output, request)
        field = None
        if isinstance(problem, GridProblem) and output.field is not None:
            field = downsample_field(output.field, request.field_size)
        self._check_reply_size(result, 0 if field is None else field[0].size)
        if field is not None:
            result.field = DistanceField.from_array(*field)

    def _check_reply_size(self, result: PlanResult, field_samples: int = 0) -> None:
        bound = replies.size_bound(result, field_samples=field_samples)
        if bound > self.settings.max_reply_bytes:
            raise ReplyTooLarge.over(bound, self.settings.max_reply_bytes)

    def _fill_commands(
        self,
        result: PlanResult,
        problem: GridProblem,
        request: PlanRequest,
        termination: Termination,
    ) -> None:
        """The commands that drive the path: the follower simulated on the plan's grid.
        A predicted collision, or no arrival in time, becomes the result's status."""
        # Imported by the first plan that asks for commands (start-up of one that does not)
        from wayplan.follower import LIMIT_NAMES, FollowerParams, rollout_on_grid

        spec = request.commands
        assert spec is not None
        run = rollout_on_grid(
            problem,
            result.path.poses_array,
            FollowerParams.of(
                spec.model_dump(include=set(LIMIT_NAMES)), spec.follower, request.robot.radius
            ),
            rate_hz=spec.rate_hz,
            max_duration_s=spec.max_duration_s,
            start_yaw=problem.start_yaw,
            goal_yaw=problem.goal_yaw,
            max_ticks=MAX_COMMAND_TICKS,
            check=lambda: termination.check("simulating the path follower"),
        )
        # On the JSON writer's 1 µm grid, as poses are: the same values in process, in a
        # reply and in a stream.
        commands, trajectory = on_pose_grid(run.commands), on_pose_grid(run.trajectory)
        collision = None if run.collision is None else trajectory[-1]
        result.commands = CommandSequence.from_arrays(
            commands,
            trajectory,
            rate_hz=spec.rate_hz,
            outcome=run.outcome,
            duration_s=run.duration_s,
            length_m=run.length_m,
            collision=None
            if collision is None
            else TimedPose(t=collision[0], x=collision[1], y=collision[2], yaw=collision[3]),
            compute_time_ms=run.compute_time_ms,
        )
        if collision is not None:
            result.status = PlanStatus.COLLISION_PREDICTED
            result.message = (
                f"the robot following the path would collide {collision[0]:.2f} s after the "
                f"start, at ({collision[1]:.3f}, {collision[2]:.3f})"
            )
        elif run.outcome == "OUT_OF_TIME":
            result.status = PlanStatus.GOAL_NOT_REACHED
            result.message = (
                f"the robot following the path did not reach the goal in "
                f"{run.duration_s:.1f} s of simulated driving (commands.max_duration_s)"
            )
        self._check_reply_size(result)

    def _fill_graph_path(
        self, result: PlanResult, problem: GraphProblem, output: PlannerOutput, request: PlanRequest
    ) -> None:
        graph = problem.graph
        # Node indices: a list or an integer array.
        order = np.asarray([] if output.nodes is None else output.nodes, dtype=np.int64)
        nodes = graph.index.ids[order]  # int64 ids stay an array (wayplan.replies)
        if nodes.dtype != np.int64:
            nodes = nodes.tolist()
        result.cost = output.cost
        poses = np.zeros((0, 3))
        if graph.has_positions:
            poses = np.zeros((len(order), 3))
            poses[:, :2] = graph.xy[order]
            result.length_m = _finish_poses(poses, getattr(request.goal, "yaw", None))
        result.path = _path_model(request, np.zeros((0, 2)), poses, nodes=nodes)

    def _fill_grid_path(
        self, result: PlanResult, problem: GridProblem, output: PlannerOutput, request: PlanRequest
    ) -> None:
        grid = problem.grid
        if output.waypoints is not None:
            waypoints = np.asarray(output.waypoints, dtype=np.float64)
            if request.smoothing == "shortcut" and waypoints.shape[1] == 2:
                # A point path (a descent's small steps, NF1's staircase): the same
                # line-of-sight shortcut as cell paths. Poses with yaw (a body's) are
                # kept: the mask checks a point, not the body.
                kept = paths.shortcut_indices(
                    grid.world_to_cells_float(waypoints),
                    problem.traversable,
                    grid.cost,
                    problem.cost_scale,
                )
                waypoints = waypoints[kept]
            poses = np.zeros((len(waypoints), 3))
            poses[:, :2] = waypoints[:, :2]
            cells = grid.world_to_cells(poses[:, :2])
            result.length_m = _finish_poses(poses, problem.goal_yaw)
            if waypoints.shape[1] == 3:
                poses[:, 2] = on_pose_grid(waypoints[:, 2])
            result.cost = (
                output.cost if output.cost is not None else waypoint_cost(problem, poses, cells)
            )
        else:
            cells = np.ascontiguousarray(output.cells, dtype=np.int64).reshape(-1, 2)
            result.cost = output.cost if output.cost is not None else path_cost(problem, cells)
            # Waypoints instead of every cell (wayplan.paths); cost then follows the segments.
            if request.smoothing == "shortcut":
                cells = paths.shortcut_cells(
                    cells, problem.traversable, grid.cost, problem.cost_scale
                )
                result.cost = paths.polyline_cost(
                    paths.centres(cells), grid.cost, problem.cost_scale
                )
            start_xy, goal_xy = problem.start_point(), problem.goal_point()
            if len(cells) == 1 and start_xy != goal_xy:
                cells = np.repeat(cells, 2, axis=0)  # one shared cell: still start to goal
            if request.max_segment_m is not None:
                points, cells = self._resampled(grid, paths.centres(cells), request.max_segment_m)
                poses = np.zeros((len(points), 3))
                poses[:, :2] = grid.cells_to_world(points - 0.5)
            else:
                poses = np.empty((len(cells), 3))
                o = grid.origin
                cell_centres(cells, o.x, o.y, o.yaw, grid.resolution, poses)
            poses, cells = _with_endpoints(
                grid, problem.traversable, poses, cells, start_xy, goal_xy
            )
            result.length_m = _finish_poses(poses, problem.goal_yaw)
        result.path = _path_model(request, cells, poses)

    def _resampled(
        self, grid: Grid, points: np.ndarray, max_segment_m: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """``points`` (cell coordinates) with no segment longer than ``max_segment_m``,
        and the cell of each point."""
        max_segment = max_segment_m / grid.resolution
        size = paths.resampled_size(points, max_segment)
        if size > self.settings.max_cells:
            raise InvalidRequest(
                f"max_segment_m {max_segment_m:g} would give {size:.3g} poses, more than "
                f"the limit of {self.settings.max_cells}",
                {"loc": ["max_segment_m"], "max": self.settings.max_cells},
            )
        points = paths.resample(points, max_segment)
        return points, np.floor(points).astype(np.int64)

    # --------------------------------------------------------- validate path

    def validate_path(
        self, request: ValidatePathRequest, *, notes: dict[str, Any] | None = None
    ) -> ValidatePathResult:
        world = self._decode(request.map, notes)
        if isinstance(world, Graph):
            raise InvalidRequest(
                "validate-path needs a grid map, not a graph", {"loc": ["map", "kind"]}
            )
        grid = maps.inflate(world, request.robot.radius)
        traversable = grid.traversable(allow_unknown=request.allow_unknown)
        poses = request.path.poses if request.path is not None else request.poses
        cells = request.path.cells if request.path is not None else request.cells
        bad: list[np.ndarray] = []
        if poses:
            xy = np.array([(p.x, p.y) for p in poses], dtype=np.float64)
            points = grid.world_to_cells_float(xy)
            # Pose k is invalid if it, or the segment from pose k-1 to it, touches a
            # cell that is not traversable (see wayplan.paths.segments_clear).
            bad.append(
                ~_cells_traversable(traversable, np.floor(points))
                | ~paths.segments_clear(points, traversable)
            )
        if cells:
            bounded = Grid.bounded_cells(cells).astype(np.float64)
            bad.append(~_cells_traversable(traversable, bounded))
        invalid = np.unique(np.concatenate([np.zeros(0, np.int64), *map(np.flatnonzero, bad)]))
        return ValidatePathResult(valid=not invalid.size, invalid_indices=invalid.tolist())

    # --------------------------------------------------------------- warm-up

    def warmup(self) -> None:
        """Compile (or load from the numba cache) every kernel, so no request pays for it."""
        from wayplan import render
        from wayplan.maps import graph_rows
        from wayplan.models import build_all
        from wayplan.planners.warmup import warm_every_planner

        build_all()  # the wire models' validators and serializers
        warm_every_planner()
        _warm_inflation()
        paths.warm()
        graph_rows.warm()  # a large graph's rows, read before validation
        render.warm()  # pictures (Accept: image/png)
        for form in ({}, {"path_encoding": "base64"}, {"path_format": "nav_msgs"}):
            self._warm_result(form)
        # The path follower (plan commands, the follow avoider): its first rollout would
        # otherwise compile inside a request's deadline.
        self._warm_result({"commands": {}})

    def _warm_result(self, form: dict[str, Any]) -> None:
        """The result kernels (poses, JSON rows) of one path form: a 4x4 plan."""
        tiny = {"kind": "costmap", "width": 4, "height": 4, "data": [0] * 16}
        request = PlanRequest.model_validate(
            {"map": tiny, "start": {"x": 0.01, "y": 0.01}, "goal": {"cell": [3, 3]}, **form}
        )
        replies.encode(self.plan(request))

    def kernel_states(self) -> list[KernelState]:
        """What the numba cache holds for each kernel, and what this process loaded."""
        from wayplan.planners.warmup import kernel_states

        return kernel_states()

    def warm_up_for(self, request: PlanRequest) -> None:
        """Do the one-off work of a first ``request`` in a process ahead of it: load the
        kernels it will run, and no others (map decoding, inflation, search, smoothing,
        result), generate its builtin map. Its planning time then measures planning
        alone. (Encoding the reply, ``wayplan.replies``, is the transport's work.)"""
        from wayplan.planners.warmup import Shape, warm_map_decoding, warm_planner

        spec = registry.get(request.planner)
        shape = Shape.of(request)
        warm_map_decoding(request.map)
        if isinstance(request.map, BuiltinMap):
            maps.builtin.builtin_grid(request.map.name)  # generated once per process
        if shape.kind == "grid" and shape.radius > 0 and not spec.capabilities.body:
            _warm_inflation()
        options = spec.parse_options(request.options)
        for problem, output in warm_planner(spec, options, shapes=[shape]):
            # Built as this request's result will be (smoothing, resampling, path form):
            # the same result kernels, with the same signatures.
            result = PlanResult(status=PlanStatus.SUCCEEDED, planner=spec.name)
            with contextlib.suppress(PlanningFailure):
                self._fill_path(result, problem, output, request)


def _warm_inflation() -> None:
    maps.inflate(Grid(np.full((2, 2), 254, dtype=np.uint8)), 2.0)


def _step_path(request: StepRequest) -> np.ndarray | None:
    """A step's path as an ``(n, 3)`` array, from poses or a plan's path object."""
    path = request.path
    if path is None:
        return None
    if isinstance(path, PathModel):
        return path.poses_array
    return np.array([(p.x, p.y, p.yaw) for p in path], dtype=np.float64).reshape(-1, 3)


def _endpoint(point: Point, which: str) -> Endpoint:
    if isinstance(point, CellPoint):
        return Endpoint(cell=(clamp_cell(point.cell[0]), clamp_cell(point.cell[1])))
    if isinstance(point, WorldPoint):
        return Endpoint(xy=(point.x, point.y), yaw=getattr(point, "yaw", None))
    raise InvalidRequest(
        f"{which}: a grid map takes {{'x','y'}} or {{'cell': [x, y]}}, not a graph node",
        {"loc": [which]},
    )


def _cells_traversable(traversable: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Per row of ``cells`` (N x 2 [x, y], as floats so that any magnitude compares
    safely): inside the map and traversable."""
    cells = cells.reshape(-1, 2)
    height, width = traversable.shape
    inside = (
        (cells[:, 0] >= 0) & (cells[:, 0] < width) & (cells[:, 1] >= 0) & (cells[:, 1] < height)
    )
    ok = np.zeros(len(cells), dtype=bool)
    index = cells[inside].astype(np.int64)
    ok[inside] = traversable[index[:, 1], index[:, 0]]
    return ok


def path_cost(problem: GridProblem, cells: np.ndarray) -> float:
    """Cost of a cell path under the grid cost model (see wayplan.grid)."""
    if len(cells) < 2:
        return 0.0
    steps = np.abs(np.diff(cells, axis=0))
    lengths = np.where((steps[:, 0] != 0) & (steps[:, 1] != 0), math.sqrt(2.0), 1.0)
    return float(np.sum(lengths * problem.step_factor_at(cells[1:])))


def waypoint_cost(problem: GridProblem, xy: np.ndarray, cells: np.ndarray) -> float:
    """Cost of a continuous path: each segment's length in cells times the step factor
    of the cell it ends in (the grid cost model of wayplan.grid, per unit length)."""
    if len(xy) < 2:
        return 0.0
    lengths = np.hypot(*np.diff(xy[:, :2], axis=0).T) / problem.grid.resolution
    h, w = problem.grid.cost.shape
    ends = np.clip(cells[1:], 0, [w - 1, h - 1])
    return float(np.sum(lengths * problem.step_factor_at(ends)))


def _with_endpoints(
    grid: Grid,
    traversable: np.ndarray,
    poses: np.ndarray,
    cells: np.ndarray,
    start_xy: tuple[float, float],
    goal_xy: tuple[float, float],
) -> tuple[np.ndarray, np.ndarray]:
    """The path from the requested start point to the requested goal point. Each replaces
    the centre of its cell, unless the segment from it to the next waypoint would touch a
    blocked cell that the centre's does not (a shortcut's long segment): then the centre
    stays and the point is added before (after) it, inside the same cell."""
    if len(poses) == 0:
        return poses, cells
    ends = grid.world_to_cells_float(np.array([start_xy, goal_xy]))
    inner = grid.world_to_cells_float(poses[[1, -2], :2]) if len(poses) > 2 else ends[::-1]
    start_ok, goal_ok = (
        bool(paths.segments_clear(np.array([end, nxt]), traversable)[1])
        for end, nxt in zip(ends, inner, strict=True)
    )
    if start_ok:
        poses[0, :2] = start_xy
    else:
        poses = np.vstack([[*start_xy, 0.0], poses])
        cells = np.vstack([cells[:1], cells])
    if goal_ok:
        poses[-1, :2] = goal_xy
    else:
        poses = np.vstack([poses, [*goal_xy, 0.0]])
        cells = np.vstack([cells, cells[-1:]])
    return poses, cells


def _path_model(
    request: PlanRequest,
    cells: np.ndarray,
    poses: np.ndarray,
    nodes: np.ndarray | list | None = None,
) -> PathModel | NavPath:
    if request.path_format == "nav_msgs":
        return NavPath.from_arrays(poses, frame_id=request.frame_id, stamp_s=time.time())
    return PathModel.from_arrays(cells, poses, encoding=request.path_encoding, nodes=nodes)


def _finish_poses(poses: np.ndarray, goal_yaw: float | None) -> float:
    """Yaw along the polyline in ``poses`` (n, 3), the last one the goal's when given,
    all on the wire's 1 µm grid; returns the length of the rounded polyline."""
    return finish_poses(
        poses, 0.0 if goal_yaw is None else goal_yaw, goal_yaw is not None, POSE_DECIMALS
    )
