"""Online avoiders: one control step from pose, goal and range scan to a velocity command.
Each module registers its avoiders when imported; add a module, with the names it
registers, to ``MODULES`` to add an avoider (looked up as planners are: ``wayplan.catalogue``)."""

MODULES: dict[str, tuple[str, ...]] = {
    "bug": ("bug1", "bug2"),
    "follow": ("follow",),
    "potential_field": ("potential_field",),
    "tangent_bug": ("tangent_bug",),
}
