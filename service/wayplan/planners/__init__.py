"""Planner plugins. Each module registers its planners when imported; add a module, with
the names it registers, to ``MODULES`` to add a planner. A planner looked up by name
imports its own module only (``wayplan.catalogue``)."""

MODULES: dict[str, tuple[str, ...]] = {
    "astar": ("astar", "dijkstra"),
    "bug": ("bug1", "bug2", "multibug"),
    "dfs": ("dfs",),
    "grassfire": ("grassfire",),
    "multipoint_potential_field": ("multipoint_potential_field",),
    "potential_field": ("potential_field",),
}
