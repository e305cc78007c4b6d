"""The colours of a picture, as RGB byte triples, and the lookup tables built from them.

Cells are coloured by their cost (the convention in :mod:`wayplan.grid`) through one
256-entry table, so the base map is a single vectorised lookup.
"""

from __future__ import annotations

import numpy as np

from wayplan.grid import INSCRIBED, LETHAL, MAX_TRAVERSABLE, UNKNOWN

FREE_RGB = (255, 255, 255)
# Cost 1..252 shades from near-white to this orange, so expensive cells stand out
# without being mistaken for obstacles.
COST_RGB = (235, 150, 70)
INSCRIBED_RGB = (200, 185, 235)  # 253: inside the robot's radius of an obstacle (inflation)
LETHAL_RGB = (0, 0, 0)
UNKNOWN_RGB = (150, 150, 150)

PATH_RGB = (20, 90, 240)
START_RGB = (0, 170, 60)
GOAL_RGB = (220, 20, 60)

# A driven trajectory and the robot's body (wayplan.render.trajectory).
TRAJECTORY_RGB = (230, 110, 0)
ROBOT_RGB = (120, 0, 160)

# The Bug planners' layer (wayplan.render.bug).
MLINE_RGB = (120, 120, 120)
BOUNDARY_RGB = (255, 200, 0)
HIT_RGB = (230, 90, 0)
LEAVE_RGB = (0, 150, 120)
GIVE_UP_RGB = (200, 0, 160)
SURVIVOR_RGB = (20, 20, 120)
# Multibug trails, one colour a bug in turn (distinct hues, none of the markers').
TRAIL_RGBS = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (23, 190, 207),
)

# Heat maps run from dark blue (low) through green to yellow (high), like viridis.
HEAT_ANCHORS = ((68, 1, 84), (59, 82, 139), (33, 145, 140), (94, 201, 98), (253, 231, 37))


def cost_table() -> np.ndarray:
    """(256, 3) uint8: the colour of each cost value."""
    table = np.empty((256, 3), dtype=np.uint8)
    shade = np.arange(MAX_TRAVERSABLE + 1, dtype=np.float64)[:, None] / MAX_TRAVERSABLE
    free, cost = np.array(FREE_RGB, dtype=np.float64), np.array(COST_RGB, dtype=np.float64)
    table[: MAX_TRAVERSABLE + 1] = np.rint(free + (cost - free) * shade)
    # Cost 1 must still differ from free, or a lightly-costed area would vanish.
    table[1 : MAX_TRAVERSABLE + 1] = np.minimum(table[1 : MAX_TRAVERSABLE + 1], 250)
    table[INSCRIBED] = INSCRIBED_RGB
    table[LETHAL] = LETHAL_RGB
    table[UNKNOWN] = UNKNOWN_RGB
    return table


def heat_table(anchors: tuple[tuple[int, int, int], ...] = HEAT_ANCHORS) -> np.ndarray:
    """(256, 3) uint8: a colour ramp through ``anchors`` (index 0 low, 255 high)."""
    stops = np.linspace(0.0, 255.0, len(anchors))
    ramp = np.arange(256, dtype=np.float64)
    channels = [np.interp(ramp, stops, [a[c] for a in anchors]) for c in range(3)]
    return np.rint(np.stack(channels, axis=1)).astype(np.uint8)


COST_TABLE = cost_table()
HEAT_TABLE = heat_table()
