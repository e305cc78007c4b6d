"""Straight segments on a grid: line of sight, cost along a segment, and the greedy
shortcut of a polyline.

Points are continuous cell coordinates: cell (i, j) is the square [i, i+1] x [j, j+1],
so a cell's centre is (i + 0.5, j + 0.5).

Line of sight is conservative: a segment is clear only if every cell whose *closed*
square it meets is traversable. A segment that passes exactly through a cell corner
therefore needs all four cells round that corner, and one running along a grid line
needs the cells on both sides; a segment can never slip between two blocked cells
that share a corner. Boundary crossings are computed in floating point, so each column
strip's row range is widened by ``EDGE_EPS`` cells: a segment within 1e-9 cells of a
cell also counts as touching it.
"""

import math

from numba import njit

from wayplan.kernels.config import JIT_NO_NRT

MAX_TRAVERSABLE = 252  # wayplan.grid's cost convention (kernels import only numpy and numba)

EDGE_EPS = 1e-9
# Rounding slack when a shortcut's cost is compared with the stretch it replaces:
# collinear steps summed one by one differ from one long segment in the last bits.
COST_SLACK = 1e-9


@njit(**JIT_NO_NRT)
def segment_clear(traversable, x0, y0, x1, y1):
    """True if every cell the closed segment touches is inside the map and traversable."""
    height, width = traversable.shape
    xmin, xmax = min(x0, x1), max(x0, x1)
    ymin, ymax = min(y0, y1), max(y0, y1)
    # Written so that NaN fails too; also keeps huge values away from int conversion.
    if not (xmin >= 0.0 and ymin >= 0.0 and xmax <= width and ymax <= height):
        return False
    dx, dy = x1 - x0, y1 - y0
    i_lo = math.ceil(xmin - 1.0 - EDGE_EPS)
    i_hi = math.floor(xmax + EDGE_EPS)
    if i_lo < 0 or i_hi >= width:
        return False
    for i in range(i_lo, i_hi + 1):
        # The part of the segment inside column strip [i, i+1] (a point when the strip
        # is only within EDGE_EPS).
        xa = min(max(xmin, float(i)), xmax)
        xb = max(min(xmax, float(i + 1)), xmin)
        if dx != 0.0:
            ta = min(max((xa - x0) / dx, 0.0), 1.0)
            tb = min(max((xb - x0) / dx, 0.0), 1.0)
            ya, yb = y0 + ta * dy, y0 + tb * dy
        else:
            ya, yb = y0, y1
        if ya > yb:
            ya, yb = yb, ya
        j_lo = math.ceil(ya - EDGE_EPS - 1.0)
        j_hi = math.floor(yb + EDGE_EPS)
        if j_lo < 0 or j_hi >= height:
            return False
        for j in range(j_lo, j_hi + 1):
            if not traversable[j, i]:
                return False
    return True


@njit(inline="always", **JIT_NO_NRT)
def _factor_at(cost, cost_per_unit, i, j):
    """The step factor of cell (i, j), as ``GridProblem.step_factor``: 1 + cost *
    cost_per_unit, with unknown (and blocked) cells counting as free."""
    height, width = cost.shape
    c = cost[min(max(j, 0), height - 1), min(max(i, 0), width - 1)]
    return 1.0 if c > MAX_TRAVERSABLE else 1.0 + cost_per_unit * c


@njit(**JIT_NO_NRT)
def segment_cost(cost, cost_per_unit, x0, y0, x1, y1):
    """Integral of the cell step factor along the segment by length, in cells.

    ``cost`` is the uint8 cell cost grid and ``cost_per_unit`` is cost_scale / 252. The
    segment is cut where it crosses grid lines; each piece is charged at the factor of
    the cell it lies in, and a piece lying on a grid line at the larger factor of the two
    cells it separates. With ``cost_per_unit`` 0 this is the segment's length.
    """
    dx, dy = x1 - x0, y1 - y0
    length = math.sqrt(dx * dx + dy * dy)
    if length == 0.0 or cost_per_unit == 0.0:
        return length
    on_column_line = dx == 0.0 and x0 == math.floor(x0)
    on_row_line = dy == 0.0 and y0 == math.floor(y0)
    # Next grid line to cross in x and in y, as an integer, and the parameter t there.
    step_x = 1 if dx > 0 else -1
    step_y = 1 if dy > 0 else -1
    kx = math.floor(x0) + 1 if dx > 0 else math.ceil(x0) - 1
    ky = math.floor(y0) + 1 if dy > 0 else math.ceil(y0) - 1
    tx = (kx - x0) / dx if dx != 0.0 else 2.0
    ty = (ky - y0) / dy if dy != 0.0 else 2.0
    total = 0.0
    t = 0.0
    while t < 1.0:
        t_next = min(tx, ty, 1.0)
        if t_next > t:
            mid = 0.5 * (t + t_next)
            i = math.floor(x0 + mid * dx)
            j = math.floor(y0 + mid * dy)
            f = _factor_at(cost, cost_per_unit, i, j)
            if on_column_line:
                f = max(f, _factor_at(cost, cost_per_unit, i - 1, j))
            if on_row_line:
                f = max(f, _factor_at(cost, cost_per_unit, i, j - 1))
            total += (t_next - t) * f
        t = t_next
        if tx <= t:
            kx += step_x
            tx = (kx - x0) / dx
        if ty <= t:
            ky += step_y
            ty = (ky - y0) / dy
    return total * length


@njit(**JIT_NO_NRT)
def polyline_cost(px, py, cost, cost_per_unit):
    total = 0.0
    for k in range(1, px.size):
        total += segment_cost(cost, cost_per_unit, px[k - 1], py[k - 1], px[k], py[k])
    return total


@njit(**JIT_NO_NRT)
def segments_clear(px, py, traversable, clear):
    """``clear[k]``: the segment from point k-1 to point k is clear (``clear[0]`` True)."""
    if px.size:
        clear[0] = True
    for k in range(1, px.size):
        clear[k] = segment_clear(traversable, px[k - 1], py[k - 1], px[k], py[k])


@njit(inline="always", **JIT_NO_NRT)
def _may_join(px, py, traversable, cost, cost_per_unit, cumulative, i, k):
    """May points i and k be joined directly, replacing the points between them?"""
    if k == i + 1:
        return True  # the original step stays whatever it is
    if not segment_clear(traversable, px[i], py[i], px[k], py[k]):
        return False
    if cost_per_unit == 0.0:
        return True  # uniform cost: a straight segment is never longer
    joined = segment_cost(cost, cost_per_unit, px[i], py[i], px[k], py[k])
    return joined <= (cumulative[k] - cumulative[i]) * (1.0 + COST_SLACK)


@njit(**JIT_NO_NRT)
def shortcut(px, py, traversable, cost, cost_per_unit, cumulative, keep):
    """Greedy line-of-sight simplification of the polyline (px, py).

    From each kept point, the next kept point is a far one that it sees and whose
    direct segment costs no more than the stretch of polyline it replaces: probes at
    doubling distances until one fails, then bisects between the last success and that
    failure (O(L log L) segment cells per straight run instead of O(L^2)). Writes the
    kept point indices into ``keep`` (size >= len(px)) and returns how many there are.
    ``cumulative`` (size len(px)) receives the polyline's cost up to each point; with
    ``cost_per_unit`` 0 (uniform cost) it is left alone and no cost is compared.
    """
    n = px.size
    if n == 0:
        return 0
    if cost_per_unit != 0.0:
        cumulative[0] = 0.0
        for k in range(1, n):
            step = segment_cost(cost, cost_per_unit, px[k - 1], py[k - 1], px[k], py[k])
            cumulative[k] = cumulative[k - 1] + step
    count = 0
    keep[count] = 0
    count += 1
    i = 0
    while i < n - 1:
        good = i + 1  # known joinable
        bad = n  # first known not joinable (n: none found)
        reach = 1
        while good < n - 1:
            k = min(i + 1 + reach, n - 1)
            if _may_join(px, py, traversable, cost, cost_per_unit, cumulative, i, k):
                good = k
                reach *= 2
            else:
                bad = k
                break
        while bad - good > 1:
            mid = (good + bad) // 2
            if _may_join(px, py, traversable, cost, cost_per_unit, cumulative, i, mid):
                good = mid
            else:
                bad = mid
        keep[count] = good
        count += 1
        i = good
    return count
