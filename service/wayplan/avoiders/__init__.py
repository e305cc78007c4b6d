"""Online avoiders: one control step from pose, goal and range scan to a velocity command.
Each module registers itself; add a module here to add an avoider."""

from wayplan.avoiders import bug, follow, potential_field, tangent_bug  # noqa: F401
