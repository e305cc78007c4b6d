"""Regulated Pure Pursuit (Coulter 1992; Macenski et al. 2023) on a polyline path, and
the closed-loop rollout of a unicycle that follows it on a grid.

One decision (:func:`pursue`) serves both the stateless ``follow`` step and the
commands of a plan (:func:`rollout`), so a robot driven step by step gets the same
commands the plan predicted. Everything is SI in the map frame; the path is an
``(n, 3)`` array of ``[x, y, yaw]`` with its cumulative length ``cum`` (``cum[0] = 0``).

The decision, in order:

* the tracked segment is the one nearest the robot among those within a window ahead
  of the last tracked one (so a path that doubles back is not skipped ahead on);
* at the goal (within ``xy_tolerance`` of the last point, near the path's end): turn in
  place to the goal's yaw, if one is given and it is off by more than ``yaw_tolerance``,
  else stop;
* the lookahead distance is ``|v| * lookahead_time`` clamped to ``[min, max]``; the
  lookahead point is where the path leaves the circle of that radius;
* a heading error to it above ``rotate_to_heading_angle`` turns the robot in place;
* else the curvature is κ = 2y / (x² + y²) in the robot frame, and the speed, from the
  limit, is scaled down by ``r / min_turning_radius`` on a tighter turn and by
  ``clearance / slowdown_distance`` near an obstacle, floored at the minimum speed, cut
  on the approach to the goal (never below the approach speed) and to what still stops
  at the goal; ω = vκ, with v lowered so |ω| stays within its limit on the same arc.
"""

import math

from numba import njit

from wayplan.kernels.config import JIT_NO_NRT
from wayplan.kernels.raycast import segment_clear

# Slots of the ``params`` vector (``wayplan.follower.FollowerParams.vector`` fills it).
MAX_V = 0
MIN_V = 1  # forward floor while driving (not while stopping or turning in place)
MAX_W = 2
ACC_V = 3
ACC_W = 4
LOOKAHEAD_TIME = 5
MIN_LOOKAHEAD = 6
MAX_LOOKAHEAD = 7
MIN_TURNING_RADIUS = 8
SLOWDOWN_DISTANCE = 9
APPROACH_DISTANCE = 10
MIN_APPROACH_V = 11
ROTATE_TO_HEADING_ANGLE = 12
XY_TOLERANCE = 13
YAW_TOLERANCE = 14
RADIUS = 15
N_PARAMS = 16

# Modes of a decision.
FOLLOWING = 0
ROTATING = 1  # in place, toward the lookahead point
ALIGNING = 2  # in place at the goal, toward its yaw
REACHED = 3

# A turn in place toward the path ends below this heading error (rad).
_ROTATE_EXIT_ANGLE = 0.1
# A hidden lookahead point is pulled in by this factor, at most this many times.
_LOOKAHEAD_CUT = 0.7
_MAX_LOOKAHEAD_CUTS = 8

# Outcomes of a rollout.
ROLLOUT_REACHED = 0
ROLLOUT_COLLISION = 1
ROLLOUT_OUT_OF_TIME = 2
ROLLOUT_RUNNING = 3  # the slice of ticks is done, the run is not

# Clearance is searched this many cells around the robot at most: beyond, the speed is
# not regulated (a bound on each tick's work, whatever the options and the resolution).
_MAX_CLEARANCE_CELLS = 32.0
# An arc is checked at this many points at most.
_MAX_ARC_SAMPLES = 256


@njit(inline="always", **JIT_NO_NRT)
def _clamp(value, low, high):
    return min(max(value, low), high)


@njit(inline="always", **JIT_NO_NRT)
def _wrap(angle):
    return math.atan2(math.sin(angle), math.cos(angle))


@njit(**JIT_NO_NRT)
def limit_velocity(v, w, v_now, w_now, v_low, v_high, w_max, acc_v, acc_w, dt):
    """The velocity a robot reaches from ``(v_now, w_now)`` when commanded ``(v, w)``
    for ``dt``: within ``[v_low, v_high]`` and ``|w| <= w_max``, and changed by at most
    accel x dt. The speed limits are applied again last: the current velocity may be out
    of them (a state from elsewhere), and they are what the robot can do at all."""
    v = _clamp(v, v_low, v_high)
    w = _clamp(w, -w_max, w_max)
    v = _clamp(v, v_now - acc_v * dt, v_now + acc_v * dt)
    w = _clamp(w, w_now - acc_w * dt, w_now + acc_w * dt)
    return _clamp(v, v_low, v_high), _clamp(w, -w_max, w_max)


@njit(inline="always", **JIT_NO_NRT)
def _turn_in_place(error, params):
    """ω toward ``error`` (rad) that can still stop on it at the angular acceleration."""
    rate = min(params[MAX_W], math.sqrt(2.0 * params[ACC_W] * abs(error)))
    return rate if error > 0 else -rate


@njit(**JIT_NO_NRT)
def track(path, cum, index, x, y, window):
    """The nearest segment to ``(x, y)`` from segment ``index`` on, among those starting
    within ``window`` metres of path length past its end (past the end: a long segment
    must not hide the next ones). Returns the segment, the nearest point on it and that
    point's path length (arc length from the start)."""
    n = path.shape[0]
    if n < 2:
        return 0, path[0, 0], path[0, 1], 0.0
    index = min(max(index, 0), n - 2)
    best, best_d = index, math.inf
    bx, by, bs = path[index, 0], path[index, 1], cum[index]
    j = index
    horizon = cum[index + 1] + window
    while j < n - 1 and cum[j] <= horizon:
        ax, ay = path[j, 0], path[j, 1]
        dx, dy = path[j + 1, 0] - ax, path[j + 1, 1] - ay
        length_sq = dx * dx + dy * dy
        t = 0.0
        if length_sq > 0.0:
            t = _clamp(((x - ax) * dx + (y - ay) * dy) / length_sq, 0.0, 1.0)
        px, py = ax + t * dx, ay + t * dy
        d = math.hypot(x - px, y - py)
        if d < best_d:
            best, best_d = j, d
            bx, by, bs = px, py, cum[j] + t * (cum[j + 1] - cum[j])
        j += 1
    return best, bx, by, bs


@njit(**JIT_NO_NRT)
def lookahead_point(path, index, px, py, x, y, distance):
    """Where the path, from the point ``(px, py)`` on segment ``index`` on, first leaves
    the circle of radius ``distance`` around ``(x, y)``; the path's end if it never does."""
    n = path.shape[0]
    ax, ay = px, py
    for j in range(index, n - 1):
        bx, by = path[j + 1, 0], path[j + 1, 1]
        if math.hypot(bx - x, by - y) >= distance:
            # |a + t(b - a) - p| = distance: a is inside, b is not, so one root in [0, 1].
            dx, dy = bx - ax, by - ay
            fx, fy = ax - x, ay - y
            a = dx * dx + dy * dy
            if a == 0.0:
                return bx, by
            b = 2.0 * (fx * dx + fy * dy)
            c = fx * fx + fy * fy - distance * distance
            root = math.sqrt(max(b * b - 4.0 * a * c, 0.0))
            t = _clamp((-b + root) / (2.0 * a), 0.0, 1.0)
            return ax + t * dx, ay + t * dy
        ax, ay = bx, by
    return path[n - 1, 0], path[n - 1, 1]


@njit(**JIT_NO_NRT)
def pursue(
    path, cum, index, x, y, yaw, v_now, clearance, goal_yaw, has_goal_yaw, params, blocked, frame,
    rotating,
):  # fmt: skip
    """One follower decision: ``(v, w, index, mode)``, the wanted command (before the
    acceleration limits), the tracked segment and what the robot is doing.

    ``rotating``: the last decision turned in place. The turn then goes on until the
    heading error is below ``_ROTATE_EXIT_ANGLE`` (hysteresis): stopping it at
    ``rotate_to_heading_angle`` would leave the robot spinning into its first arc.

    With a map (``blocked`` non-empty, ``frame`` its placement), a lookahead point the
    robot cannot see in a straight line is pulled closer along the path until it can:
    pure pursuit cuts corners by about the lookahead distance, and on a grid path that
    hugs an obstacle that cut would run into it."""
    n = path.shape[0]
    max_lookahead = params[MAX_LOOKAHEAD]
    index, px, py, s = track(path, cum, index, x, y, 2.0 * max_lookahead + params[MAX_V])
    remaining = cum[n - 1] - s + math.hypot(x - px, y - py)
    goal_x, goal_y = path[n - 1, 0], path[n - 1, 1]
    to_goal = math.hypot(goal_x - x, goal_y - y)
    if to_goal <= params[XY_TOLERANCE] and cum[n - 1] - s <= max_lookahead:
        if has_goal_yaw:
            error = _wrap(goal_yaw - yaw)
            if abs(error) > params[YAW_TOLERANCE]:
                return 0.0, _turn_in_place(error, params), index, ALIGNING
        return 0.0, 0.0, index, REACHED
    lookahead = _clamp(abs(v_now) * params[LOOKAHEAD_TIME], params[MIN_LOOKAHEAD], max_lookahead)
    lx, ly = lookahead_point(path, index, px, py, x, y, lookahead)
    if blocked.shape[0] > 0:
        fx, fy = _cell(x, y, frame)
        for _ in range(_MAX_LOOKAHEAD_CUTS):
            gx, gy = _cell(lx, ly, frame)
            if segment_clear(blocked, fx, fy, gx, gy) or lookahead < frame[4]:
                break
            lookahead *= _LOOKAHEAD_CUT
            lx, ly = lookahead_point(path, index, px, py, x, y, lookahead)
    c, sn = math.cos(yaw), math.sin(yaw)
    dx, dy = lx - x, ly - y
    ahead, left = c * dx + sn * dy, -sn * dx + c * dy
    heading_error = math.atan2(left, ahead)
    turn_above = _ROTATE_EXIT_ANGLE if rotating else params[ROTATE_TO_HEADING_ANGLE]
    if abs(heading_error) > turn_above:
        return 0.0, _turn_in_place(heading_error, params), index, ROTATING
    distance_sq = ahead * ahead + left * left
    curvature = 2.0 * left / distance_sq if distance_sq > 0.0 else 0.0
    if blocked.shape[0] > 0 and not _arc_clear(
        blocked, frame, x, y, yaw, curvature, _arc_length(math.sqrt(distance_sq), curvature)
    ):
        # The arc bulges into an obstacle the chord misses: face the point first (a
        # disc turning in place hits nothing), then the arc is close to the chord.
        return 0.0, _turn_in_place(heading_error, params), index, ROTATING
    v = params[MAX_V]
    if curvature != 0.0:
        radius = 1.0 / abs(curvature)
        if radius < params[MIN_TURNING_RADIUS]:
            v *= radius / params[MIN_TURNING_RADIUS]
    if clearance < params[SLOWDOWN_DISTANCE]:
        v *= max(clearance, 0.0) / params[SLOWDOWN_DISTANCE]
    v = max(v, params[MIN_V])
    if remaining < params[APPROACH_DISTANCE]:
        approach = params[MAX_V] * remaining / params[APPROACH_DISTANCE]
        v = min(v, max(approach, params[MIN_APPROACH_V]))
    # Never faster than still stops at the goal.
    stop = math.sqrt(2.0 * params[ACC_V] * max(remaining - 0.5 * params[XY_TOLERANCE], 0.0))
    v = min(v, max(stop, params[MIN_APPROACH_V]), params[MAX_V])
    w = v * curvature
    if abs(w) > params[MAX_W]:
        v = params[MAX_W] / abs(curvature)
        w = params[MAX_W] if w > 0 else -params[MAX_W]
    return v, w, index, FOLLOWING


@njit(inline="always", **JIT_NO_NRT)
def _arc_length(chord, curvature):
    """Length of the arc of ``curvature`` through a point ``chord`` away, tangent to the
    heading at the start."""
    half_angle = math.asin(min(abs(curvature) * chord * 0.5, 1.0))
    return chord if half_angle < 1e-9 else 2.0 * half_angle / abs(curvature)


@njit(**JIT_NO_NRT)
def _arc_clear(blocked, frame, x, y, yaw, curvature, length):
    """Whether a robot centre driven ``length`` metres along the arc of ``curvature``
    from ``(x, y, yaw)`` stays on unblocked cells (checked every half cell, or at
    ``_MAX_ARC_SAMPLES`` points on a longer arc)."""
    steps = min(max(1, math.ceil(length / (0.5 * frame[4]))), _MAX_ARC_SAMPLES)
    ds = length / steps
    for k in range(1, steps + 1):
        s = k * ds
        turn = curvature * s
        half = 0.5 * turn
        sinc = math.sin(half) / half if abs(half) > 1e-4 else 1.0 - half * half / 6.0
        px = x + s * sinc * math.cos(yaw + half)
        py = y + s * sinc * math.sin(yaw + half)
        if _blocked_at(blocked, px, py, frame):
            return False
    return True


@njit(**JIT_NO_NRT)
def path_lengths(path, out):
    """``out[i]``: the path's length from its first point to point ``i``."""
    total = 0.0
    out[0] = 0.0
    for i in range(1, path.shape[0]):
        total += math.hypot(path[i, 0] - path[i - 1, 0], path[i, 1] - path[i - 1, 1])
        out[i] = total
    return total


@njit(inline="always", **JIT_NO_NRT)
def _cell(x, y, frame):
    """Continuous cell coordinates of a map-frame point (``frame``: origin x, y, cos,
    sin of its yaw, resolution)."""
    dx, dy = x - frame[0], y - frame[1]
    return (frame[2] * dx + frame[3] * dy) / frame[4], (-frame[3] * dx + frame[2] * dy) / frame[4]


@njit(**JIT_NO_NRT)
def map_clearance(lethal, fx, fy, reach_cells):
    """Cells from the point ``(fx, fy)`` (continuous cell coordinates) to the nearest
    edge of a lethal cell, searched within ``reach_cells``; ``inf`` when none is that
    close."""
    h, w = lethal.shape
    reach = math.ceil(reach_cells)
    cx, cy = math.floor(fx), math.floor(fy)
    best = math.inf
    for j in range(max(cy - reach, 0), min(cy + reach + 1, h)):
        # Distance along y to the cell's nearest edge (0 inside the cell's row band).
        ey = max(j - fy, 0.0, fy - (j + 1))
        if ey >= best:
            continue
        for i in range(max(cx - reach, 0), min(cx + reach + 1, w)):
            if lethal[j, i]:
                ex = max(i - fx, 0.0, fx - (i + 1))
                d = math.hypot(ex, ey)
                if d < best:
                    best = d
    return best


@njit(inline="always", **JIT_NO_NRT)
def _blocked_at(blocked, x, y, frame):
    fx, fy = _cell(x, y, frame)
    i, j = math.floor(fx), math.floor(fy)
    h, w = blocked.shape
    if not (0 <= i < w and 0 <= j < h):
        return True
    return blocked[j, i] != 0


# Slots of a rollout's ``state`` vector, carried from one slice of ticks to the next.
S_X, S_Y, S_YAW, S_V, S_W, S_INDEX, S_MODE = range(7)
N_STATE = 7


@njit(**JIT_NO_NRT)
def rollout(
    path, cum, state, goal_yaw, has_goal_yaw, params, dt, blocked, lethal, frame,
    out_commands, out_poses, k_start, k_stop,
):  # fmt: skip
    """Ticks ``k_start..k_stop`` of a unicycle following ``path``: one :func:`pursue`
    decision every ``dt``, limited by :func:`limit_velocity` and held for ``dt`` along
    the exact arc. ``state`` (``S_*``: pose, velocity, tracked segment, mode) comes in
    and goes out, so a caller runs the ticks in slices and checks its deadline between
    them. ``out_commands[k]`` is ``[t, v, w]`` of tick k and ``out_poses[k]``
    ``[t, x, y, yaw]`` at its start (one more row than commands: the pose after the
    last command). Each motion is checked against ``blocked`` (non-zero: the robot's
    centre may not be there; outside the map is blocked) at steps of at most half a
    cell; ``lethal`` gives the clearance the speed is regulated by.

    Returns ``(ticks, outcome)``: ``ROLLOUT_REACHED`` once the robot stands at the goal
    with a zero command, ``ROLLOUT_COLLISION`` (``out_poses[ticks]`` is the first
    blocked pose), ``ROLLOUT_OUT_OF_TIME`` when the buffers are full, or
    ``ROLLOUT_RUNNING`` at ``k_stop``."""
    max_ticks = out_commands.shape[0]
    resolution = frame[4]
    radius = params[RADIUS]
    reach = min((params[SLOWDOWN_DISTANCE] + radius) / resolution + 1.0, _MAX_CLEARANCE_CELLS)
    x, y, yaw, v, w = state[S_X], state[S_Y], state[S_YAW], state[S_V], state[S_W]
    index, mode = int(state[S_INDEX]), int(state[S_MODE])
    # Clearance is 1-Lipschitz in the position: from the last one measured, at (mx, my),
    # it is at least that less the distance moved, so while that bound is beyond the
    # slowdown distance nothing needs measuring.
    mx, my, measured = x, y, -math.inf
    for k in range(k_start, min(k_stop, max_ticks)):
        t = k * dt
        out_poses[k, 0], out_poses[k, 1], out_poses[k, 2], out_poses[k, 3] = t, x, y, yaw
        clearance = math.inf  # as far as the speed is concerned
        if (
            params[SLOWDOWN_DISTANCE] > 0.0
            and measured - math.hypot(x - mx, y - my) < params[SLOWDOWN_DISTANCE]
        ):
            fx, fy = _cell(x, y, frame)
            edge = map_clearance(lethal, fx, fy, reach)
            mx, my = x, y
            if edge == math.inf:  # nothing within reach: at least that far
                measured = (math.floor(reach) - 1.0) * resolution - radius
            else:
                measured = clearance = edge * resolution - radius
        want_v, want_w, index, mode = pursue(
            path, cum, index, x, y, yaw, v, clearance, goal_yaw, has_goal_yaw, params,
            blocked, frame, mode == ROTATING,
        )  # fmt: skip
        v, w = limit_velocity(
            want_v, want_w, v, w, 0.0, params[MAX_V], params[MAX_W],
            params[ACC_V], params[ACC_W], dt,
        )  # fmt: skip
        out_commands[k, 0], out_commands[k, 1], out_commands[k, 2] = t, v, w
        if mode == REACHED and v == 0.0 and w == 0.0:
            out_poses[k + 1, 0] = t + dt
            out_poses[k + 1, 1], out_poses[k + 1, 2], out_poses[k + 1, 3] = x, y, yaw
            return k + 1, ROLLOUT_REACHED
        # The arc, in sub-steps no longer than half a cell, each one checked.
        sub = max(1, math.ceil(abs(v) * dt / (0.5 * resolution)))
        h = dt / sub
        for m in range(sub):
            half = 0.5 * w * h
            sinc = math.sin(half) / half if abs(half) > 1e-4 else 1.0 - half * half / 6.0
            chord = v * h * sinc
            x += chord * math.cos(yaw + half)
            y += chord * math.sin(yaw + half)
            yaw = _wrap(yaw + w * h)
            if _blocked_at(blocked, x, y, frame):
                out_poses[k + 1, 0] = t + (m + 1) * h
                out_poses[k + 1, 1], out_poses[k + 1, 2], out_poses[k + 1, 3] = x, y, yaw
                return k + 1, ROLLOUT_COLLISION
    state[S_X], state[S_Y], state[S_YAW], state[S_V], state[S_W] = x, y, yaw, v, w
    state[S_INDEX], state[S_MODE] = index, mode
    if k_stop < max_ticks:
        return k_stop, ROLLOUT_RUNNING
    out_poses[max_ticks, 0] = max_ticks * dt
    out_poses[max_ticks, 1], out_poses[max_ticks, 2], out_poses[max_ticks, 3] = x, y, yaw
    return max_ticks, ROLLOUT_OUT_OF_TIME
