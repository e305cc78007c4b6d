"""Wire models: the contract every transport speaks.

Requests and results are separate models; ``schemas/`` is generated from them.
Units are SI (metres, radians, milliseconds where named ``_ms``) and frames
follow REP-103: x forward/east, y left/north, yaw counter-clockwise.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal, NotRequired, get_args

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    field_serializer,
    model_validator,
)
from typing_extensions import TypedDict

from wayplan import wire
from wayplan.errors import ErrorCode, PlanStatus, StepStatus
from wayplan.options import Options

FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
NodeId = int | str


# defer_build: a model's validator and serializer are built when it is first used, not
# at import. A process that plans once (the CLI) builds the few models a plan touches,
# not all of them (~50 ms of start-up); a service builds them all in its warm-up
# (build_all), so no request pays for it.
_DEFERRED = ConfigDict(defer_build=True)


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", **_DEFERRED)


# --------------------------------------------------------------------- points


class Pose2D(_Model):
    """A pose in the map frame."""

    x: FiniteFloat
    y: FiniteFloat
    yaw: FiniteFloat = 0.0


class WorldPoint(_Model):
    """A position in the map frame, metres; ``yaw`` is accepted and ignored by grid planners."""

    x: FiniteFloat
    y: FiniteFloat
    yaw: FiniteFloat | None = None


class CellPoint(_Model):
    """A grid cell ``[x, y]`` = (column, row) in the map's row order."""

    cell: tuple[int, int]


class NodePoint(_Model):
    """A node of an explicit graph, by id."""

    node: NodeId


def _point_tag(value: Any) -> str | None:
    """Which point a value is, from its keys, so a bad point gets one error, not one
    per point type."""
    if not isinstance(value, dict):
        return (
            type(value).__name__ if isinstance(value, WorldPoint | CellPoint | NodePoint) else None
        )
    if "cell" in value:
        return "CellPoint"
    if "node" in value:
        return "NodePoint"
    return "WorldPoint" if "x" in value or "y" in value else None


Point = Annotated[
    Annotated[WorldPoint, Tag("WorldPoint")]
    | Annotated[CellPoint, Tag("CellPoint")]
    | Annotated[NodePoint, Tag("NodePoint")],
    Discriminator(
        _point_tag,
        custom_error_type="invalid_point",
        custom_error_message="a point is {'x', 'y'[, 'yaw']} in metres, {'cell': [x, y]} "
        "or {'node': id}",
    ),
]


# ----------------------------------------------------------------------- maps


class MapOrigin(_Model):
    """Pose of cell (0, 0)'s outer corner in the map frame (map_server's ``origin``)."""

    x: FiniteFloat = 0.0
    y: FiniteFloat = 0.0
    yaw: FiniteFloat = 0.0


Resolution = Annotated[float, Field(gt=0, allow_inf_nan=False, description="metres per cell")]
Dimension = Annotated[int, Field(gt=0)]


class _RasterMap(_Model):
    """Row-major cells, ``index = y * width + x``, row 0 at the bottom (y-min).
    ``encoding: base64`` sends ``data`` as the raw bytes, base64-encoded."""

    width: Dimension
    height: Dimension
    resolution: Resolution = 0.05
    origin: MapOrigin = MapOrigin()
    encoding: Literal["json", "base64"] = "json"
    data: list[int] | str


class OccupancyGridMap(_RasterMap):
    """``nav_msgs/OccupancyGrid``. Values: ``-1`` unknown, ``>= lethal_threshold`` lethal,
    anything between 0 and the threshold traversable with a cost that grows with the
    value. As base64, the raw int8 (or uint8) bytes."""

    kind: Literal["occupancy_grid"]
    lethal_threshold: int = Field(100, ge=1, le=100)


class CostmapMap(_RasterMap):
    """A Nav2 costmap (``nav2_msgs/Costmap`` values): 0 free, 1..252 cost, 253 inscribed,
    254 lethal, 255 unknown. Same layout and encodings as ``occupancy_grid``."""

    kind: Literal["costmap"]


class MovingAIMap(_Model):
    """A Moving AI ``.map`` file's text. The first text row is y = 0; resolution 1 m."""

    kind: Literal["movingai"]
    text: str
    resolution: Resolution = 1.0


class MapServerMap(_Model):
    """A map_server map: the YAML text and the image it names, base64-encoded (PGM or PNG)."""

    kind: Literal["map_server"]
    yaml: str
    image: str = Field(description="base64 of the PGM (P5/P2) or PNG file named by the YAML")


class ImageMap(_Model):
    """A bare PGM/PNG image read with map_server's rules and the parameters given here."""

    kind: Literal["image"]
    image: str = Field(description="base64 of a PGM (P5/P2) or PNG file")
    resolution: Resolution = 0.05
    origin: MapOrigin = MapOrigin()
    mode: Literal["trinary", "scale", "raw"] = "trinary"
    negate: bool = False
    occupied_thresh: float = Field(0.65, ge=0, le=1)
    free_thresh: float = Field(0.25, ge=0, le=1)


class GraphNode(TypedDict):
    """One node of the row form. ``x``/``y`` (metres) are given for every node or for none."""

    __pydantic_config__ = ConfigDict(extra="forbid")  # type: ignore[misc]

    id: NodeId
    x: NotRequired[FiniteFloat | None]
    y: NotRequired[FiniteFloat | None]


# A TypedDict, not a model: validating one costs a fraction of building a model, which
# shows on graphs of 10^5 edges. "from" is a keyword, hence the functional syntax.
EdgeCost = Annotated[float, Field(ge=0, allow_inf_nan=False)]
GraphEdge = TypedDict("GraphEdge", {"from": NodeId, "to": NodeId, "cost": EdgeCost})
GraphEdge.__pydantic_config__ = ConfigDict(extra="forbid")  # type: ignore[attr-defined]

# A column is a JSON list or a string: the base64 of the little-endian int64 (ids) or
# float64 (positions, costs) values. Either way it becomes one numpy array, never a
# Python object per element.
IdColumn = Annotated[
    list[NodeId] | str,
    Field(union_mode="left_to_right", description="node ids, or base64 of int64 LE ids"),
]
FloatColumn = Annotated[
    list[FiniteFloat] | str,
    Field(union_mode="left_to_right", description="numbers, or base64 of float64 LE values"),
]
CostColumn = Annotated[
    list[EdgeCost] | str,
    Field(union_mode="left_to_right", description="costs >= 0, or base64 of float64 LE costs"),
]


class GraphNodeColumns(_Model):
    """The columnar node form: ``id[i]`` is at ``(x[i], y[i])``; x and y both or neither."""

    # A large body's row lists are read straight into this form (and the edges' into
    # GraphEdgeColumns) as numpy columns by maps/graph_rows.py: in the service a
    # column may also be an ndarray.

    id: IdColumn
    x: FloatColumn | None = None
    y: FloatColumn | None = None


class GraphEdgeColumns(_Model):
    """The columnar edge form: edge ``i`` goes ``from[i] -> to[i]`` at ``cost[i] >= 0``."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True)

    from_: IdColumn = Field(alias="from")
    to: IdColumn
    cost: CostColumn


class GraphMap(_Model):
    """An explicit graph, undirected unless ``directed`` is true. ``nodes`` and ``edges``
    are each a list of rows or an object of columns (the faster form for large graphs;
    docs/http.md). Ids are unique ints or strings; costs finite and >= 0."""

    kind: Literal["graph"]
    nodes: Annotated[list[GraphNode] | GraphNodeColumns, Field(union_mode="left_to_right")]
    edges: Annotated[list[GraphEdge] | GraphEdgeColumns, Field(union_mode="left_to_right")]
    directed: bool = False


class RosPoint(_Model):
    """``geometry_msgs/Point``."""

    x: FiniteFloat = 0.0
    y: FiniteFloat = 0.0
    z: FiniteFloat = 0.0


class Vector3(RosPoint):
    """``geometry_msgs/Vector3``: the same three fields as a point."""


class RosQuaternion(_Model):
    """``geometry_msgs/Quaternion``."""

    x: FiniteFloat = 0.0
    y: FiniteFloat = 0.0
    z: FiniteFloat = 0.0
    w: FiniteFloat = 1.0


class RosPose(_Model):
    """``geometry_msgs/Pose``."""

    position: RosPoint = RosPoint()
    orientation: RosQuaternion = RosQuaternion()


class RosMapMetaData(_Model):
    """``nav_msgs/MapMetaData``."""

    map_load_time: dict[str, Any] | None = Field(None, description="ignored")
    resolution: Resolution
    width: Dimension
    height: Dimension
    origin: RosPose = Field(
        RosPose(),
        description="pose of cell (0, 0)'s outer corner; the orientation must be a rotation "
        "about z (yaw), as map_server writes it",
    )


class RosOccupancyGridMap(_Model):
    """A ``nav_msgs/OccupancyGrid`` message as ROS tools dump it to JSON (``header``,
    ``info``, ``data``); ``kind`` may be left out. Decoded as ``occupancy_grid``: ``data``
    holds the int8 values (-1 unknown, 0..100) or, as rosbridge sends them, their bytes
    as base64 text."""

    kind: Literal["ros_occupancy_grid"] = "ros_occupancy_grid"
    header: dict[str, Any] = Field(default_factory=dict, description="std_msgs/Header; ignored")
    info: RosMapMetaData
    data: list[int] | str


class BuiltinMap(_Model):
    """A map the service ships; ``GET /v1/maps`` lists them."""

    kind: Literal["builtin"]
    name: str


_MAP_KINDS = {
    get_args(model.model_fields["kind"].annotation)[0]: model
    for model in (
        OccupancyGridMap,
        RosOccupancyGridMap,
        CostmapMap,
        MovingAIMap,
        MapServerMap,
        ImageMap,
        GraphMap,
        BuiltinMap,
    )
}


def _map_tag(value: Any) -> str | None:
    """The map's ``kind``; a ``nav_msgs/OccupancyGrid`` message (``info`` and ``data``,
    no ``kind``) is ``ros_occupancy_grid``."""
    if not isinstance(value, dict):
        kind = getattr(value, "kind", None)
    elif "kind" not in value and "info" in value and "data" in value:
        kind = "ros_occupancy_grid"
    else:
        kind = value.get("kind")
    return kind if isinstance(kind, str) and kind in _MAP_KINDS else None


MapSpec = Annotated[
    Annotated[OccupancyGridMap, Tag("occupancy_grid")]
    | Annotated[RosOccupancyGridMap, Tag("ros_occupancy_grid")]
    | Annotated[CostmapMap, Tag("costmap")]
    | Annotated[MovingAIMap, Tag("movingai")]
    | Annotated[MapServerMap, Tag("map_server")]
    | Annotated[ImageMap, Tag("image")]
    | Annotated[GraphMap, Tag("graph")]
    | Annotated[BuiltinMap, Tag("builtin")],
    Discriminator(
        _map_tag,
        custom_error_type="invalid_map_kind",
        custom_error_message=f"a map has a 'kind' (one of {', '.join(_MAP_KINDS)}) or is a "
        "nav_msgs/OccupancyGrid message ('info' and 'data')",
    ),
]


# ------------------------------------------------------------------- requests


FOOTPRINT_MAX_VERTICES = 64
FOOTPRINT_MAX_COORDINATE = 100.0  # metres from the robot's origin
FOOTPRINT_MIN_AREA = 1e-6  # m²


class RobotModel(_Model):
    radius: float = Field(
        0.0,
        ge=0,
        allow_inf_nan=False,
        description="metres; cells closer "
        "than this to a lethal cell are blocked (configuration space)",
    )
    footprint: list[tuple[FiniteFloat, FiniteFloat]] | None = Field(
        None,
        max_length=FOOTPRINT_MAX_VERTICES,
        description="the robot's outline [[x, y], ...] in the robot frame, metres (as "
        "Nav2's footprint parameter): 3..64 vertices, a simple polygon with an area. Used "
        "by planners that check the body (multipoint_potential_field), in place of the "
        "radius; the other planners inflate by the radius",
    )

    @model_validator(mode="after")
    def _simple_footprint(self) -> RobotModel:
        if self.footprint is not None:
            footprint_problem = _footprint_problem(np.array(self.footprint, dtype=np.float64))
            if footprint_problem:
                raise ValueError(f"footprint: {footprint_problem}")
        return self

    @property
    def footprint_array(self) -> np.ndarray | None:
        """The footprint as a float64 ``(n, 2)`` array, or None."""
        if self.footprint is None:
            return None
        return np.array(self.footprint, dtype=np.float64).reshape(-1, 2)


def _footprint_problem(polygon: np.ndarray) -> str | None:
    """Why ``polygon`` (n, 2) is no robot outline, or None: too few or many vertices,
    too far out, a zero-length edge, no area, or two edges that cross or touch."""
    n = len(polygon)
    if not 3 <= n <= FOOTPRINT_MAX_VERTICES:
        return f"needs 3..{FOOTPRINT_MAX_VERTICES} vertices, got {n}"
    if np.abs(polygon).max() > FOOTPRINT_MAX_COORDINATE:
        return f"vertices must be within {FOOTPRINT_MAX_COORDINATE:g} m of the robot's origin"
    ends = np.roll(polygon, -1, axis=0)
    if (np.hypot(*(ends - polygon).T) == 0).any():
        return "two consecutive vertices are equal (do not repeat the first at the end)"
    area = 0.5 * float(np.sum(polygon[:, 0] * ends[:, 1] - ends[:, 0] * polygon[:, 1]))
    if abs(area) < FOOTPRINT_MIN_AREA:
        return f"the polygon has no area (|area| < {FOOTPRINT_MIN_AREA:g} m²)"
    # Every pair of edges that share no vertex must not meet (closed segments).
    i, j = np.triu_indices(n, k=2)
    keep = (j - i) % n != n - 1  # the last and first edges share vertex 0
    i, j = i[keep], j[keep]
    a, b, c, d = polygon[i], ends[i], polygon[j], ends[j]

    def orient(p, q, r):
        return np.sign(
            (q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0])
        )

    def on_segment(p, q, r):  # r on the closed segment pq, given that it is collinear
        return (np.minimum(p, q) <= r).all(axis=1) & (r <= np.maximum(p, q)).all(axis=1)

    o1, o2, o3, o4 = orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b)
    meets = (o1 != o2) & (o3 != o4) & (o1 * o2 <= 0) & (o3 * o4 <= 0)
    meets |= (o1 == 0) & on_segment(a, b, c)
    meets |= (o2 == 0) & on_segment(a, b, d)
    meets |= (o3 == 0) & on_segment(c, d, a)
    meets |= (o4 == 0) & on_segment(c, d, b)
    if meets.any():
        k = int(np.argmax(meets))
        return f"edges {int(i[k])} and {int(j[k])} cross: the polygon must be simple"
    return None


# ------------------------------------------------------------- robot motion

# A plan's commands run at most this long (simulated), whatever the request asks.
MAX_COMMAND_DURATION_S = 1800.0
MAX_COMMAND_RATE_HZ = 50.0
MAX_COMMAND_TICKS = int(MAX_COMMAND_DURATION_S * MAX_COMMAND_RATE_HZ)


class VelocityLimits(_Model):
    """A differential-drive robot's velocity limits (REP-103, SI): forward only."""

    max_linear_speed: float = Field(0.5, gt=0, le=100, allow_inf_nan=False, description="m/s")
    min_linear_speed: float = Field(
        0.25,
        ge=0,
        le=100,
        allow_inf_nan=False,
        description="m/s: the path follower drives no slower than this while it is not "
        "stopping or turning in place (Nav2 RPP's regulated_linear_scaling_min_speed)",
    )
    max_angular_speed: float = Field(1.5, gt=0, le=100, allow_inf_nan=False, description="rad/s")
    max_linear_accel: float = Field(1.0, gt=0, le=1000, allow_inf_nan=False, description="m/s²")
    max_angular_accel: float = Field(3.0, gt=0, le=1000, allow_inf_nan=False, description="rad/s²")

    @model_validator(mode="after")
    def _min_below_max(self) -> VelocityLimits:
        if self.min_linear_speed > self.max_linear_speed:
            raise ValueError(
                f"min_linear_speed {self.min_linear_speed:g} exceeds max_linear_speed "
                f"{self.max_linear_speed:g}"
            )
        return self


class FollowerOptions(Options):
    """The path follower's parameters (Regulated Pure Pursuit; names after Nav2's)."""

    lookahead_time_s: float = Field(
        1.5, gt=0, le=60, description="s: the lookahead distance is |v| times this, clamped"
    )
    min_lookahead_m: float = Field(0.3, gt=0, le=20, description="m")
    max_lookahead_m: float = Field(0.9, gt=0, le=20, description="m")
    min_turning_radius_m: float = Field(
        0.9, ge=0, le=1000, description="m: on a tighter arc the speed is scaled by r / this"
    )
    slowdown_distance_m: float = Field(
        0.5,
        ge=0,
        le=10,
        description="m of clearance (robot edge to obstacle) below which the speed is "
        "scaled by clearance / this; 0: no slowing near obstacles",
    )
    approach_distance_m: float = Field(
        0.6, gt=0, le=100, description="m of path left where the approach to the goal slows"
    )
    min_approach_speed: float = Field(0.05, gt=0, le=10, description="m/s near the goal")
    rotate_to_heading_angle: float = Field(
        0.785, gt=0, le=math.pi, description="rad: a larger heading error turns in place"
    )
    xy_goal_tolerance: float = Field(0.1, gt=0, le=100, description="m")
    yaw_goal_tolerance: float = Field(
        0.25, gt=0, le=math.pi, description="rad (when the goal has a yaw)"
    )

    @model_validator(mode="after")
    def _lookahead_range(self) -> FollowerOptions:
        if self.min_lookahead_m > self.max_lookahead_m:
            raise ValueError(
                f"min_lookahead_m {self.min_lookahead_m:g} exceeds max_lookahead_m "
                f"{self.max_lookahead_m:g}"
            )
        return self


class CommandsRequest(VelocityLimits):
    """Ask a plan for the velocity commands that drive it: the robot (``robot.radius``
    and these limits) follows the planned path in simulation at ``rate_hz``, and the
    result carries the timed commands and the predicted, collision-checked trajectory."""

    rate_hz: float = Field(
        20.0, ge=1, le=MAX_COMMAND_RATE_HZ, allow_inf_nan=False, description="control rate"
    )
    follower: FollowerOptions = FollowerOptions()
    max_duration_s: float | None = Field(
        None,
        gt=0,
        le=MAX_COMMAND_DURATION_S,
        allow_inf_nan=False,
        description="s of simulated driving; default: 1.5 x the path's length at the "
        "slowest driving speed (min_linear_speed, else min_approach_speed) + 30 s",
    )
    realtime: bool = Field(
        False,
        description="streams (HTTP /v1/plan/stream, Zenoh robot channel): send each "
        "command at its time, at rate_hz; false: as fast as possible",
    )
    heartbeat_timeout_s: float | None = Field(
        1.0,
        gt=0,
        le=60,
        allow_inf_nan=False,
        description="Zenoh robot streams: with no message on wayplan/robot/<id>/heartbeat "
        "for this long, the stream stops and publishes a zero command; null: no watchdog",
    )


class PlanRequest(_Model):
    """Plan a path from ``start`` to ``goal`` on ``map`` with ``planner``."""

    map: MapSpec
    start: Point
    goal: Point
    planner: str = "astar"
    options: dict[str, Any] = Field(
        default_factory=dict,
        description="planner options; GET /v1/planners gives each planner's schema",
    )
    robot: RobotModel = RobotModel()
    tolerance: float = Field(
        0.0,
        ge=0,
        allow_inf_nan=False,
        description="metres; if the goal cell is blocked the nearest free cell within this is used",
    )
    allow_unknown: bool = False
    smoothing: Literal["none", "shortcut"] = Field(
        "none",
        description="none: a pose per path cell; shortcut: a few waypoints joined by "
        "straight segments that touch only traversable cells, never longer than the cell path",
    )
    max_segment_m: float | None = Field(
        None,
        gt=0,
        allow_inf_nan=False,
        description="metres; segments longer than this are split into equal pieces",
    )
    cost_scale: float = Field(
        1.0,
        ge=0,
        allow_inf_nan=False,
        description="weight of cell "
        "costs: a step into cost c costs length * (1 + cost_scale*c/252)",
    )
    deadline_ms: float | None = Field(None, gt=0, allow_inf_nan=False)
    max_expansions: int | None = Field(None, gt=0)
    request_id: str | None = Field(None, max_length=128)
    path_encoding: Literal["json", "base64"] = Field(
        "json",
        description="how the path's poses and cells are sent: JSON arrays, or base64 of "
        "little-endian float64 [x, y, yaw] x N and int32 [x, y] x N",
    )
    path_format: Literal["wayplan", "nav_msgs"] = Field(
        "wayplan",
        description="'nav_msgs': the path is a nav_msgs/Path message (header.frame_id, "
        "poses[].pose.position/orientation), JSON only",
    )
    frame_id: str = Field("map", max_length=256, description="header.frame_id of a nav_msgs path")
    field_size: tuple[Annotated[int, Field(ge=1)], Annotated[int, Field(ge=1)]] | None = Field(
        None,
        description="[w, h]: a returned field is shrunk by a whole factor to fit "
        "(each sample the mean of its block's reachable cells)",
    )
    commands: CommandsRequest | None = Field(
        None, description="also return the velocity commands that drive the path (grids)"
    )

    @model_validator(mode="after")
    def _nav_msgs_is_json(self) -> PlanRequest:
        if self.path_format == "nav_msgs" and self.path_encoding != "json":
            raise ValueError("path_format 'nav_msgs' is JSON: path_encoding must be 'json'")
        return self


class ValidatePathRequest(_Model):
    """Check a path against a map, like Nav2's IsPathValid: each pose or cell must be
    traversable, and so must every cell the segment between two consecutive poses
    touches. ``path`` takes a plan result's ``path`` object as it came."""

    map: MapSpec
    poses: list[Pose2D] | None = None
    cells: list[tuple[int, int]] | None = None
    path: PathModel | None = None
    robot: RobotModel = RobotModel()
    allow_unknown: bool = False

    @model_validator(mode="after")
    def _one_path(self) -> ValidatePathRequest:
        if sum(part is not None for part in (self.poses, self.cells, self.path)) != 1:
            raise ValueError("give exactly one of 'poses', 'cells' or 'path'")
        if self.path is not None and not (self.path.poses or self.path.cells):
            raise ValueError("'path' has neither poses nor cells")
        return self


# -------------------------------------------------------------------- results


def _pose_item(row: np.ndarray) -> Pose2D:
    return Pose2D.model_construct(x=float(row[0]), y=float(row[1]), yaw=float(row[2]))


def _cell_item(row: np.ndarray) -> tuple[int, int]:
    return int(row[0]), int(row[1])


def _node_item(row: np.ndarray) -> int:
    return int(row[0])


class PoseRow(TypedDict):
    """A pose of a JSON path, ``{"x", "y", "yaw"}``: validated like Pose2D, but read as a
    dict (about half the cost of a model per pose) and kept as an array row."""

    __pydantic_config__ = ConfigDict(extra="forbid")  # type: ignore[misc]
    x: FiniteFloat
    y: FiniteFloat
    yaw: FiniteFloat


# A path's cells travel as int32 in the base64 form, so the JSON form has the same range.
PathCellIndex = Annotated[int, Field(ge=-(2**31), le=2**31 - 1)]


class PathModel(_Model):
    """A path: ``cells`` [x, y] and ``poses`` {x, y, yaw}, index for index (graphs:
    ``nodes`` and, when the nodes have positions, ``poses``). The first pose is the
    requested start and the last the requested goal (a cell-given point: its centre;
    a goal moved by ``tolerance``: the used cell's centre).

    With ``encoding: base64``, ``poses`` is base64 of little-endian float64
    ``[x, y, yaw] x N`` and ``cells`` of int32 ``[x, y] x N``. Either way
    ``poses_array`` (N x 3 float64) and ``cells_array`` (N x 2 int64) give numpy arrays,
    and ``poses``/``cells`` read as sequences of poses and cell tuples."""

    encoding: Literal["json", "base64"] = "json"
    cells: list[tuple[PathCellIndex, PathCellIndex]] | str = Field(default_factory=list)
    poses: list[PoseRow] | str = Field(default_factory=list)
    nodes: list[NodeId] | None = None

    @classmethod
    def from_arrays(
        cls,
        cells: np.ndarray,
        poses: np.ndarray,
        *,
        encoding: Literal["json", "base64"] = "json",
        nodes: np.ndarray | list[NodeId] | None = None,
    ) -> PathModel:
        """A path from arrays that are already valid (no per-pose validation). Integer
        node ids may come as an int64 array: they stay one (written by the compiled
        row writer), read as a sequence of ints."""
        if isinstance(nodes, np.ndarray) and nodes.dtype == np.int64:
            nodes = wire.Rows(nodes.reshape(-1, 1), _node_item)
        return cls.model_construct(
            encoding=encoding,
            cells=wire.Rows(np.asarray(cells, dtype=np.int64).reshape(-1, 2), _cell_item),
            poses=wire.Rows(np.asarray(poses, dtype=np.float64).reshape(-1, 3), _pose_item),
            nodes=nodes,
        )

    @model_validator(mode="after")
    def _as_arrays(self) -> PathModel:
        # Both wire forms read back as the same arrays.
        if isinstance(self.cells, str):
            cells = wire.from_b64(self.cells, "<i4", 2).astype(np.int64)
        else:
            cells = np.array(self.cells, dtype=np.int64).reshape(-1, 2)
        if isinstance(self.poses, str):
            poses = wire.from_b64(self.poses, "<f8", 3)
        else:
            rows = self.poses
            poses = np.fromiter(
                (v for p in rows for v in (p["x"], p["y"], p["yaw"])), np.float64, 3 * len(rows)
            )
        self.cells = wire.Rows(cells, _cell_item)
        self.poses = wire.Rows(poses.reshape(-1, 3), _pose_item)
        return self

    # The wire path goes through wayplan.replies; these keep model_dump (and the
    # serialization schema) right.
    @field_serializer("poses")
    def _poses_out(self, value: Any) -> list[PoseRow] | str:
        if not isinstance(value, wire.Rows):
            return value
        if self.encoding == "base64":
            return wire.b64_array(value.array, "<f8")
        return [{"x": x, "y": y, "yaw": a} for x, y, a in value.array.tolist()]

    @field_serializer("nodes")
    def _nodes_out(self, value: Any) -> list[NodeId] | None:
        return value.array[:, 0].tolist() if isinstance(value, wire.Rows) else value

    @field_serializer("cells")
    def _cells_out(self, value: Any) -> list[tuple[int, int]] | str:
        if not isinstance(value, wire.Rows):
            return value
        if self.encoding == "base64":
            return wire.b64_array(value.array, "<i4")
        return [(x, y) for x, y in value.array.tolist()]

    @property
    def poses_array(self) -> np.ndarray:
        return _rows_array(self.poses, 3)

    @property
    def cells_array(self) -> np.ndarray:
        return _rows_array(self.cells, 2)


def _rows_array(rows: Any, columns: int) -> np.ndarray:
    if isinstance(rows, wire.Rows):
        return rows.array
    return np.zeros((0, columns))


class Time(_Model):
    """``builtin_interfaces/Time`` (ROS 1's ``secs``/``nsecs`` are accepted and ignored)."""

    model_config = ConfigDict(extra="ignore")

    sec: int = 0
    nanosec: int = 0


class Header(_Model):
    """``std_msgs/Header`` as ROS tools dump it (``seq`` and other extras are ignored)."""

    model_config = ConfigDict(extra="ignore")

    frame_id: str = Field("map", max_length=256)
    stamp: Time = Time()


class RosPoseStamped(_Model):
    """``geometry_msgs/PoseStamped`` as a nav_msgs/Path element (the path's header
    covers every pose, so no per-pose header)."""

    pose: RosPose


def _nav_item(row: np.ndarray) -> RosPoseStamped:
    x, y, yaw = (float(v) for v in row)
    return RosPoseStamped.model_construct(
        pose=RosPose.model_construct(
            position=RosPoint.model_construct(x=x, y=y, z=0.0),
            orientation=RosQuaternion.model_construct(
                x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)
            ),
        )
    )


def yaw_of(qz: np.ndarray, qw: np.ndarray) -> np.ndarray:
    """Yaw of planar quaternions (x = y = 0), in (-pi, pi]."""
    return np.arctan2(2.0 * qw * qz, 1.0 - 2.0 * qz * qz)


def planar_quaternion(yaw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(z, w) of the rotation by ``yaw`` about z."""
    return np.sin(yaw / 2.0), np.cos(yaw / 2.0)


class NavPath(_Model):
    """``nav_msgs/Path`` (``path_format: nav_msgs``), as a ROS bridge forwards it.
    ``poses_array`` gives the poses as N x 3 float64 [x, y, yaw]."""

    header: Header
    poses: list[RosPoseStamped] = Field(default_factory=list)

    @classmethod
    def from_arrays(cls, poses: np.ndarray, *, frame_id: str, stamp_s: float) -> NavPath:
        sec = math.floor(stamp_s)
        header = Header(frame_id=frame_id, stamp=Time(sec=sec, nanosec=int((stamp_s - sec) * 1e9)))
        rows = wire.Rows(np.asarray(poses, dtype=np.float64).reshape(-1, 3), _nav_item)
        return cls.model_construct(header=header, poses=rows)

    @model_validator(mode="after")
    def _as_arrays(self) -> NavPath:
        if not isinstance(self.poses, wire.Rows):
            poses = self.poses
            xy = np.array([(p.pose.position.x, p.pose.position.y) for p in poses]).reshape(-1, 2)
            qz = np.array([p.pose.orientation.z for p in poses], dtype=np.float64)
            qw = np.array([p.pose.orientation.w for p in poses], dtype=np.float64)
            array = np.column_stack([xy, yaw_of(qz, qw)])
            self.poses = wire.Rows(array, _nav_item)
        return self

    @field_serializer("poses")
    def _rows(self, value: Any) -> list[RosPoseStamped]:
        return list(value)

    @property
    def poses_array(self) -> np.ndarray:
        return _rows_array(self.poses, 3)


class DistanceField(_Model):
    """A per-cell field (row-major like the map, ``-1`` where unreachable) as base64 of
    little-endian float32 ``height x width``. ``scale`` cells of the map per sample
    side: more than 1 when ``field_size`` asked for a smaller field (each sample the
    mean of its block's reachable cells). ``array`` gives it as a numpy array."""

    width: int
    height: int
    scale: int = 1
    encoding: Literal["base64"] = "base64"
    data: str

    @classmethod
    def from_array(cls, field: np.ndarray, scale: int = 1) -> DistanceField:
        """``field`` (h, w), already downsampled by ``scale`` (see wire.downsample_field)."""
        return cls.model_construct(
            width=field.shape[1],
            height=field.shape[0],
            scale=scale,
            encoding="base64",
            data=wire.b64_array(field, "<f4"),
        )

    @property
    def array(self) -> np.ndarray:
        return wire.from_b64(self.data, "<f4", self.width).reshape(self.height, self.width)


def _path_format(value: Any) -> str:
    """Which path model a result's ``path`` is: a nav_msgs/Path has a ``header``."""
    if isinstance(value, dict):
        return "nav_msgs" if "header" in value else "wayplan"
    return "nav_msgs" if isinstance(value, NavPath) else "wayplan"


class EncodedCells(_Model):
    """A list of grid cells, compactly: ``data`` is base64 of little-endian int32
    ``[x0, y0, x1, y1, ...]``. At most ``MAX_ANNOTATION_CELLS`` are sent; ``count`` is
    how many there were and ``truncated`` says whether only the first ones are here."""

    encoding: Literal["base64-int32-xy"] = "base64-int32-xy"
    count: int
    truncated: bool = False
    data: str


class PlanEvent(_Model):
    """One event of a Bug run, in order: a ``hit`` (motion to goal meets an obstacle),
    a ``leave`` (the bug leaves the boundary for the goal), ``give_up`` (the goal is
    unreachable from there); for Multibug also ``split``, ``killed`` and ``goal``."""

    kind: Literal["hit", "leave", "give_up", "split", "killed", "goal"]
    cell: tuple[int, int]
    distance_to_goal: float = Field(description="from the cell's centre, cells")
    path_index: int = Field(
        description="index of the cell in the walked path (the bug's own for Multibug)"
    )
    bug: int | None = None
    other: int | None = Field(
        None, description="split: the left child (the right is other + 1); killed: the bug met"
    )


class BugNode(_Model):
    """One bug of a Multibug run: where it was born (its parent split there) and how it
    ended (``at_goal``, ``killed`` by the bug in ``other``, ``gave_up``, ``split``, or
    ``alive`` when the run stopped while it still moved)."""

    id: int
    parent: int | None
    hand: Literal["left", "right"]
    fate: Literal["alive", "at_goal", "killed", "gave_up", "split"]
    born_at: tuple[int, int]
    ended_at: tuple[int, int]
    length_cells: float
    other: int | None = None


class PlanAnnotations(_Model):
    """What a planner adds for plotting and checking a plan; each section is present
    only for planners that produce it (``docs/bugs.md`` reads the Bug ones)."""

    m_line: tuple[tuple[int, int], tuple[int, int]] | None = Field(
        None, description="the start-goal segment the Bug planners move along (cells)"
    )
    events: list[PlanEvent] | None = None
    events_truncated: bool = False
    boundary: EncodedCells | None = Field(
        None, description="every cell walked while following an obstacle boundary"
    )
    walked: EncodedCells | None = Field(
        None, description="the path as walked, before any shortening (Multibug: the survivor)"
    )
    bugs: list[BugNode] | None = None
    alternatives: list[EncodedCells] | None = Field(
        None, description="Multibug: other bugs' paths to the goal, shortest first"
    )
    reason: str | None = Field(None, description="why the planner gave up, when it did")


class TimedTwist(_Model):
    """A ``geometry_msgs/Twist`` to apply ``t`` seconds after the first command."""

    t: float
    linear: Vector3 = Vector3()
    angular: Vector3 = Vector3()


class TimedPose(_Model):
    """A map-frame pose ``t`` seconds after the first command."""

    t: float
    x: float
    y: float
    yaw: float


def _twist_item(row: np.ndarray) -> TimedTwist:
    return TimedTwist.model_construct(
        t=float(row[0]),
        linear=Vector3.model_construct(x=float(row[1]), y=0.0, z=0.0),
        angular=Vector3.model_construct(x=0.0, y=0.0, z=float(row[2])),
    )


def _timed_pose_item(row: np.ndarray) -> TimedPose:
    return TimedPose.model_construct(
        t=float(row[0]), x=float(row[1]), y=float(row[2]), yaw=float(row[3])
    )


class CommandSequence(_Model):
    """The commands that drive a plan's path, from a simulated run of the path
    follower: one per control tick, and the poses the robot is predicted to pass."""

    rate_hz: float
    outcome: Literal["REACHED", "COLLISION_PREDICTED", "OUT_OF_TIME"]
    duration_s: float = Field(description="s from the first command to the last")
    length_m: float = Field(description="m the robot is predicted to drive")
    commands: list[TimedTwist] = Field(default_factory=list)
    trajectory: list[TimedPose] = Field(
        default_factory=list, description="the pose at each command's t, then the final one"
    )
    collision: TimedPose | None = Field(None, description="the first colliding pose")
    compute_time_ms: float = 0.0

    @classmethod
    def from_arrays(
        cls, commands: np.ndarray, trajectory: np.ndarray, **fields: Any
    ) -> CommandSequence:
        """From ``commands`` ``[t, v, w] x N`` and ``trajectory`` ``[t, x, y, yaw] x M``,
        already valid (no per-row validation)."""
        return cls.model_construct(
            commands=wire.Rows(np.asarray(commands, dtype=np.float64).reshape(-1, 3), _twist_item),
            trajectory=wire.Rows(
                np.asarray(trajectory, dtype=np.float64).reshape(-1, 4), _timed_pose_item
            ),
            **fields,
        )

    @model_validator(mode="after")
    def _as_arrays(self) -> CommandSequence:
        # A parsed reply reads back as the same arrays as a built one.
        if not isinstance(self.commands, wire.Rows):
            rows = np.array(
                [(c.t, c.linear.x, c.angular.z) for c in self.commands], dtype=np.float64
            )
            self.commands = wire.Rows(rows.reshape(-1, 3), _twist_item)
        if not isinstance(self.trajectory, wire.Rows):
            rows = np.array([(p.t, p.x, p.y, p.yaw) for p in self.trajectory], dtype=np.float64)
            self.trajectory = wire.Rows(rows.reshape(-1, 4), _timed_pose_item)
        return self

    @field_serializer("commands")
    def _commands_out(self, value: Any) -> list[dict[str, Any]]:
        if not isinstance(value, wire.Rows):
            return value
        return [
            {"t": t, "linear": {"x": v}, "angular": {"z": w}} for t, v, w in value.array.tolist()
        ]

    @field_serializer("trajectory")
    def _trajectory_out(self, value: Any) -> list[dict[str, float]]:
        if not isinstance(value, wire.Rows):
            return value
        return [{"t": t, "x": x, "y": y, "yaw": a} for t, x, y, a in value.array.tolist()]

    @property
    def commands_array(self) -> np.ndarray:
        """``[t, linear.x, angular.z] x N``."""
        return self.commands.array  # type: ignore[union-attr]

    @property
    def trajectory_array(self) -> np.ndarray:
        """``[t, x, y, yaw] x M``."""
        return self.trajectory.array  # type: ignore[union-attr]


class StreamDone(_Model):
    """The last event of a plan stream (HTTP ``done``) once the path and every command
    are sent, or the stream was cut short (``status``: a ``StreamStop``)."""

    status: str = Field(
        description="the plan's status (SUCCEEDED, COLLISION_PREDICTED, ...), or why the "
        "stream stopped early: SUPERSEDED, STOPPED, HEARTBEAT_LOST"
    )
    commands_sent: int = 0
    duration_s: float = Field(0.0, description="s from the first command sent to the last")
    message: str = ""
    request_id: str | None = None


class PlanResult(_Model):
    status: PlanStatus
    planner: str
    path: Annotated[
        Annotated[PathModel, Tag("wayplan")] | Annotated[NavPath, Tag("nav_msgs")],
        Discriminator(_path_format),
    ] = Field(default_factory=PathModel)
    cost: float | None = Field(
        None,
        description="sum of edge costs (cells for grids; for a planner's continuous "
        "waypoints, each segment's length in cells times the cost factor of the cell it "
        "ends in)",
    )
    length_m: float | None = None
    expanded: int = 0
    planning_time_ms: float = 0.0
    message: str = ""
    start_cell: tuple[int, int] | None = None
    goal_cell: tuple[int, int] | None = Field(
        None, description="the goal cell used, after tolerance"
    )
    field: DistanceField | None = None
    annotations: PlanAnnotations | None = None
    commands: CommandSequence | None = Field(
        None, description="the velocity commands that drive the path, when asked for"
    )
    request_id: str | None = None


class ValidatePathResult(_Model):
    valid: bool
    invalid_indices: list[int]


class PlannerInfo(_Model):
    name: str
    description: str
    map_kinds: list[Literal["grid", "graph"]]
    options_schema: dict[str, Any]


class BuiltinMapInfo(_Model):
    name: str
    description: str
    width: int
    height: int
    resolution: float


class HealthReply(_Model):
    """``GET /healthz``: the process is alive and answering."""

    status: Literal["ok"] = "ok"


class ReadinessReply(_Model):
    """``GET /readyz``: ready once every kernel is compiled and Zenoh (when enabled) is up."""

    ready: bool
    kernels: bool = Field(description="every planner's kernels are compiled or loaded")
    zenoh: Literal["up", "down", "disabled"]


class KernelState(_Model):
    """One compiled kernel and the numba cache (``NUMBA_CACHE_DIR``, else ``__pycache__``)."""

    module: str
    kernel: str
    cache_dir: str
    cached: bool = Field(description="the cache on disk holds this kernel (an index file)")
    loaded_from_cache: int = Field(description="signatures this process loaded from the cache")
    compiled: int = Field(description="signatures this process compiled (not in the cache)")


class VersionReply(_Model):
    """``GET /version``: the package version and the kernels' cache state."""

    version: str
    kernels_ready: bool = Field(description="warm-up is done: every kernel is loaded")
    kernels: list[KernelState]


class ServiceStatus(_Model):
    """``GET /v1/status``: the work in flight in this process right now."""

    plans_in_flight: int = Field(
        description="plans admitted to the plan worker pool (running or waiting for a "
        "worker), from every transport"
    )
    plan_capacity: int = Field(description="plan workers + queue slots; beyond it, BUSY")
    steps_in_flight: int = Field(description="steps admitted to the step worker pool")
    streams_open: int = Field(
        description="HTTP plan streams open: planning, or pacing commands (which holds no "
        "plan worker)"
    )


class ErrorItem(BaseModel):
    """One reason a request cannot run. Extra keys are facts about it (``valid``: the
    valid names; ``max_cells``, ``retry_after_s``, ...)."""

    model_config = ConfigDict(extra="allow", **_DEFERRED)

    loc: list[str | int] = Field(
        description="path to the offending field; [] for the whole request"
    )
    msg: str
    type: str = Field(description="pydantic's error type, or the error code in lower case")


class ErrorDetail(_Model):
    code: ErrorCode
    message: str
    details: list[ErrorItem] = Field(default_factory=list)


class ErrorReply(_Model):
    error: ErrorDetail


# ------------------------------------------------------------- online steps

MAX_SCAN_BEAMS = 10_000
MAX_STATE_CHARS = 8_192


Range = Annotated[
    float | None,
    Field(
        description="metres; null, 'inf', '-inf', 'nan' or a value outside "
        "[range_min, range_max] is no return (REP-117)"
    ),
]


class LaserScan(_Model):
    """``sensor_msgs/LaserScan`` in the robot frame (x forward, angles counter-clockwise).
    Beam ``i`` points at ``angle_min + i * angle_increment``."""

    model_config = ConfigDict(extra="ignore")  # time_increment, scan_time, intensities

    header: Header | None = None
    angle_min: FiniteFloat
    angle_max: FiniteFloat
    angle_increment: FiniteFloat
    range_min: FiniteFloat = Field(0.0, ge=0)
    range_max: FiniteFloat = Field(gt=0)
    ranges: list[Range] = Field(max_length=MAX_SCAN_BEAMS)


class StepRobot(VelocityLimits):
    """The robot model of a step: footprint radius and velocity limits (REP-103, SI)."""

    radius: float = Field(0.1, ge=0, le=100, allow_inf_nan=False, description="metres")


class Velocity(_Model):
    """The robot's current velocity: forward speed (m/s) and yaw rate (rad/s)."""

    linear: FiniteFloat = 0.0
    angular: FiniteFloat = 0.0


class Goal2D(_Model):
    """A goal position in the pose's frame; ``yaw`` is kept for avoiders that use it."""

    x: FiniteFloat
    y: FiniteFloat
    yaw: FiniteFloat | None = None


# A path sent with every step stays small enough to parse within a control period.
MAX_STEP_PATH_POSES = 20_000


class StepRequest(_Model):
    """One control period of an online avoider: pose, goal and scan in, one command out.
    ``pose`` and ``goal`` are in one frame (odom or map); ``scan`` is in the robot frame."""

    avoider: str = "potential_field"
    pose: Pose2D
    goal: Goal2D
    scan: LaserScan | None = Field(None, description="no scan: nothing is in sight")
    path: Annotated[list[Pose2D], Field(max_length=MAX_STEP_PATH_POSES)] | PathModel | None = Field(
        None,
        description="the path to follow (avoider 'follow'): poses, or a plan result's "
        "path object as it came",
    )
    robot: StepRobot = StepRobot()
    velocity: Velocity | None = Field(
        None, description="the current velocity; default: the last command, from the state"
    )
    dt: float = Field(0.1, gt=0, le=2.0, allow_inf_nan=False, description="control period, s")
    options: dict[str, Any] = Field(
        default_factory=dict,
        description="avoider options; GET /v1/avoiders gives each avoider's schema",
    )
    state: str | None = Field(
        None,
        max_length=MAX_STATE_CHARS,
        description="the previous reply's state token, unchanged; null on the first step",
    )
    request_id: str | None = Field(None, max_length=128)


class Twist(_Model):
    """``geometry_msgs/Twist``: ``linear.x`` forward speed, ``angular.z`` yaw rate."""

    linear: Vector3 = Vector3()
    angular: Vector3 = Vector3()


class StepResult(_Model):
    status: StepStatus
    avoider: str
    command: Twist
    mode: str = Field(description="what the avoider is doing, e.g. MOTION_TO_GOAL")
    events: list[str] = Field(default_factory=list, description="what happened in this step")
    state: str = Field(description="send back unchanged with the next step")
    distance_to_goal: float
    step_time_ms: float = 0.0
    message: str = ""
    request_id: str | None = None


class AvoiderInfo(_Model):
    name: str
    description: str
    modes: list[str]
    options_schema: dict[str, Any]


def wire_models() -> list[type[BaseModel]]:
    """Every model this module defines."""
    return [
        value
        for value in globals().values()
        if isinstance(value, type) and issubclass(value, BaseModel) and value.__module__ == __name__
    ]


def build_all() -> None:
    """Build every wire model that is not built yet (see ``_DEFERRED``)."""
    for model in wire_models():
        if not model.__pydantic_complete__:
            model.model_rebuild()
