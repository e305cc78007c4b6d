"""The path follower as an avoider: one Regulated Pure Pursuit step along the request's
path (``wayplan.follower``), the tracked segment kept in the state.

It is the decision a plan's ``commands`` simulate, with the clearance taken from the
scan (the nearest return, less the robot's radius) instead of the map. The goal's yaw,
when the request's goal has one, is turned to in place at the end.
"""

from __future__ import annotations

from wayplan.avoiders.base import StepInput, StepOutput
from wayplan.avoiders.registry import register
from wayplan.errors import InvalidRequest, StepStatus
from wayplan.follower import MODES, FollowerParams, Track, decide, scan_clearance
from wayplan.models import FollowerOptions


@register(
    "follow",
    description="Regulated Pure Pursuit along the request's path: lookahead scaled with "
    "speed, slowing on tight curves, near scan returns and on the approach, turning in "
    "place on a large heading error and to the goal's yaw",
    options=FollowerOptions,
    modes=tuple(MODES.values()),
)
def follow_step(inp: StepInput, options: FollowerOptions, memory: dict) -> StepOutput:
    if inp.path is None or len(inp.path) == 0:
        raise InvalidRequest(
            "avoider 'follow' needs a path: the poses to follow", {"loc": ["path"]}
        )
    track = Track.of(inp.path)
    index = int(memory.get("index", 0))
    if not 0 <= index < len(track.path):
        index = 0  # a state from another path: track it afresh
    limits = inp.limits
    params = FollowerParams.of(
        {
            "max_linear_speed": limits.max_linear_speed,
            "min_linear_speed": inp.min_linear_speed,
            "max_angular_speed": limits.max_angular_speed,
            "max_linear_accel": limits.max_linear_accel,
            "max_angular_accel": limits.max_angular_accel,
        },
        options,
        inp.radius,
    )
    decision = decide(
        track,
        index,
        (inp.x, inp.y, inp.yaw),
        inp.linear,
        scan_clearance(inp.scan.hits, inp.radius),
        inp.goal_yaw,
        params,
        rotating=bool(memory.get("rotating", False)),
    )
    state = {"index": decision.index, "rotating": decision.rotating}
    if decision.reached:
        events = [] if memory.get("reached") else ["GOAL_REACHED"]
        return StepOutput(
            StepStatus.GOAL_REACHED, 0.0, 0.0, decision.mode, state | {"reached": True}, events
        )
    return StepOutput(StepStatus.RUNNING, decision.linear, decision.angular, decision.mode, state)
