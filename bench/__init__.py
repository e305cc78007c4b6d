"""Wayplan benchmarks (not tests): ``python -m bench`` from the repository root.

``python -m bench`` runs the planner benchmark (ours against pyastar2d, tcod,
python-pathfinding, networkx, scipy and a compiled BFS floor); ``python -m bench
http`` and ``python -m bench zenoh`` run the transport benchmarks when their
modules are present. See bench/README.md.
"""
