"""Simulation pieces for a robot on a grid map: a unicycle (differential-drive) model
with velocity and acceleration limits, a LaserScan simulator that ray-casts on the
map, and footprint collision checks. No transports: tests, benchmarks and the
simulated robot client drive them directly; ``drive`` runs the closed loop through
any transport's step. ``wayplan_sim.cli`` is the ``wayplan sim`` command (modes in
``mission``, the stream mode's command source in ``stream``, pictures in ``picture``)."""

from wayplan_sim.collision import collides
from wayplan_sim.drive import COLLIDED, Robot, Run, Tick, drive, grid_scanner, step_request
from wayplan_sim.laser import LaserScan, ScanGeometry, blocking_cells, simulate_scan
from wayplan_sim.unicycle import Limits, Twist, UnicycleState, limit_command, step

__all__ = [
    "COLLIDED",
    "LaserScan",
    "Limits",
    "Robot",
    "Run",
    "ScanGeometry",
    "Tick",
    "Twist",
    "UnicycleState",
    "blocking_cells",
    "collides",
    "drive",
    "grid_scanner",
    "limit_command",
    "simulate_scan",
    "step",
    "step_request",
]
