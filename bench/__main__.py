"""``python -m bench``: the planner benchmark (default), or a transport benchmark.

    python -m bench [planners] [--quick] [--repeat N] [--only NAME[,NAME]] [--json OUT]
    python -m bench http [ARGS...]     # bench/http_bench.py main(argv), if present
    python -m bench zenoh [ARGS...]    # bench/zenoh_bench.py main(argv), if present

Run from the repository root with the service on the path, e.g.
``PYTHONPATH=service:clients:. python -m bench``.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import json
import math
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

SUBCOMMANDS = {"http": "bench.http_bench", "zenoh": "bench.zenoh_bench"}


# -- rows, timing --------------------------------------------------------------------


@dataclass
class Row:
    solver: str
    rule: str
    times: list[float] = field(default_factory=list)  # seconds
    expanded: int | None = None
    cost: float | None = None
    note: list[str] = field(default_factory=list)
    ratios: list[tuple[str, float]] = field(default_factory=list)  # (ours row, ours/this)
    ours: bool = False
    error: str | None = None
    batch: int = 1  # calls per timed sample
    compare: tuple[str, ...] = ()  # our rows this row is compared with (same rule)

    @property
    def runs(self) -> str:
        if not self.times:
            return "-"
        return f"{len(self.times)}" if self.batch == 1 else f"{len(self.times)}x{self.batch}"

    @property
    def key(self) -> tuple[str, str]:
        return self.solver, self.rule

    @property
    def median_ms(self) -> float:
        return statistics.median(self.times) * 1e3 if self.times else math.nan

    @property
    def min_ms(self) -> float:
        return min(self.times) * 1e3 if self.times else math.nan


@dataclass
class Settings:
    repeat: int
    budget_s: float  # stop repeating a slow row after this much timed work (>= 3 runs)
    min_sample_s: float = 0.02  # shorter calls are timed in batches


def prepare(case, settings: Settings):
    """One untimed call (compiles, warms caches; its result is the one checked) and a
    second to size the batch: a call shorter than ``min_sample_s`` is timed in batches
    and a sample is the batch time / batch. Returns (outcome, batch)."""
    result = case.finish(case.run())
    t0 = time.perf_counter()
    case.run()
    once = time.perf_counter() - t0
    if once >= settings.min_sample_s:
        return result, 1
    return result, min(10_000, 1 + int(settings.min_sample_s / once))


def sample(case, batch: int) -> float:
    """Seconds per call over one batch. Only ``case.run`` is timed, never ``finish``."""
    t0 = time.perf_counter()
    for _ in range(batch):
        case.run()
    return (time.perf_counter() - t0) / batch


# -- one map ---------------------------------------------------------------------------


NCC = "no_corner_cutting"
ALWAYS = "always"
REL_INT = 1.7e-4  # sqrt 2 ~ 1414/1000 is 1.5e-4 low: relative slack for tcod's integer costs


class MapRun:
    def __init__(self, bm, settings: Settings, log: Callable[[str], None]):
        from bench.planners import make_problem

        self.bm = bm
        self.settings = settings
        self.log = log
        self.free = bm.cost == 0
        self.problem = make_problem(bm.cost, bm.start, bm.goal)
        self.rows: list[Row] = []
        self.outcomes: dict[tuple[str, str], object] = {}
        self.cases: dict[tuple[str, str], object] = {}
        self.mismatches: list[str] = []

    def row(self, key) -> Row | None:
        return next((r for r in self.rows if r.key == key), None)

    def cost_of(self, key) -> float | None:
        r = self.row(key)
        return None if r is None else r.cost

    def add(
        self,
        solver: str,
        rule: str,
        case,
        *,
        ours: bool = False,
        compare: tuple[str, ...] = (),
    ) -> Row:
        """Register a row: run its case untimed (warm-up, result for the checks); the
        timing comes later, in ``time_rows``."""
        row = Row(solver, rule, ours=ours, compare=compare)
        if case.build_s is not None:
            row.note.append(f"build {case.build_s * 1e3:.0f} ms")
        self.rows.append(row)
        t0 = time.perf_counter()
        try:
            out, row.batch = prepare(case, self.settings)
        except Exception as exc:  # a peer failing is reported, not fatal
            row.error = f"{type(exc).__name__}: {exc}"
            self.log(f"  {solver:<28} {rule:<18} FAILED {row.error}")
            if ours:  # our planner failing on a solvable problem is a bug
                self.mismatch(row, f"FAILED {row.error}")
            else:
                row.note.append(f"FAILED {row.error}")
            return row
        self.cases[row.key] = case
        self.outcomes[row.key] = out
        row.cost, row.expanded = out.cost, out.expanded
        self.log(f"  {solver:<28} {rule:<18} warmed up in {time.perf_counter() - t0:.2f} s")
        return row

    def time_rows(self) -> None:
        """Round-robin: each round takes one sample of every row, so a burst of load
        from elsewhere on the machine spreads over all rows instead of skewing the one
        being timed; a row stops once it has 3 samples and ``budget_s`` of timed work.
        The garbage collector is off during samples (as timeit does)."""
        rows = [r for r in self.rows if r.key in self.cases]
        spent = dict.fromkeys((r.key for r in rows), 0.0)
        t0 = time.perf_counter()
        enabled = gc.isenabled()
        try:
            for i in range(self.settings.repeat):
                gc.collect()
                gc.disable()
                for r in rows:
                    if i >= 3 and spent[r.key] > self.settings.budget_s:
                        continue
                    dt = sample(self.cases[r.key], r.batch)
                    r.times.append(dt)
                    spent[r.key] += dt * r.batch
                if enabled:
                    gc.enable()
        finally:
            if enabled:
                gc.enable()
        self.cases.clear()
        for r in rows:
            for name in r.compare:
                ref = self.row((name, r.rule))
                if ref is not None and ref.times and r.times:
                    r.ratios.append((name, ref.median_ms / r.median_ms))
        self.log(
            f"  timed {len(rows)} rows x {self.settings.repeat} rounds in "
            f"{time.perf_counter() - t0:.1f} s"
        )

    def path_note(self, row: Row, rule: str, *, check_cost: bool) -> float | None:
        """Check the row's path under ``rule``; returns its sqrt-2 length."""
        from bench.planners import check_path

        out = self.outcomes.get(row.key)
        if out is None:
            return None
        problem, length, _ = check_path(out.cells, self.free, self.bm.start, self.bm.goal, rule)
        if problem:
            self.mismatch(row, f"path illegal under {rule}: {problem}")
            return None
        if check_cost and not math.isclose(length, row.cost, rel_tol=1e-9, abs_tol=1e-9):
            self.mismatch(row, f"reported cost {row.cost:.6f} != its path's length {length:.6f}")
        return length

    def mismatch(self, row: Row, text: str) -> None:
        row.note.append(f"MISMATCH: {text}")
        self.mismatches.append(f"{self.bm.name}: {row.solver} [{row.rule}]: {text}")

    def agree(self, row: Row, ref_key, *, rel: float = 1e-9, what: str | None = None) -> None:
        from bench.peers import isclose

        ref = self.cost_of(ref_key)
        if ref is None or row.cost is None:
            return
        label = what or f"{ref_key[0]} [{ref_key[1]}]"
        if isclose(row.cost, ref, rel):
            row.note.append(f"cost = {label} ✓")
        else:
            self.mismatch(row, f"cost {row.cost:.6f} != {label} {ref:.6f}")

    # -- the rows ----------------------------------------------------------------------

    def run_ours(self) -> None:
        from bench.planners import bucket_sweep, heap_sweep, planner_call

        p = self.problem
        for rule in (ALWAYS, NCC):
            r = self.add("astar", rule, planner_call("astar", p, diagonal=rule), ours=True)
            self.path_note(r, rule, check_cost=True)
            if r.cost is not None and not r.error:
                r.note.append("path legal, cost = its length ✓")
        if self.bm.optimal is not None:
            r = self.row(("astar", NCC))
            if r is not None and r.cost is not None:
                if math.isclose(r.cost, self.bm.optimal, rel_tol=1e-5, abs_tol=5e-3):
                    r.note.append(f"= scenario optimum {self.bm.optimal:g} ✓")
                else:
                    self.mismatch(r, f"cost {r.cost:.6f} != scenario optimum {self.bm.optimal}")
        r = self.add("dijkstra", NCC, planner_call("dijkstra", p, diagonal=NCC), ours=True)
        self.path_note(r, NCC, check_cost=True)
        self.agree(r, ("astar", NCC))
        for rule in (ALWAYS, NCC):
            fn = bucket_sweep(p, rule)
            if fn is not None:
                r = self.add("dijkstra sweep", rule, fn, ours=True)
                r.note.append("the Dijkstra planner's bucket-queue kernel, goal -1")
                self.agree(r, ("astar", rule), what=f"astar [{rule}] at the start")
            r = self.add("heap sweep", rule, heap_sweep(p, rule), ours=True)
            r.note.append("A* heap kernel, h = 0, goal -1 (Dijkstra's fallback)")
            self.agree(r, ("astar", rule), what=f"astar [{rule}] at the start")
            if fn is not None:
                self._field_check(self.row(("heap sweep", rule)), ("dijkstra sweep", rule))
            elif self.row(("dijkstra sweep", rule)) is None:
                self.rows[-1].solver = "dijkstra sweep"  # the heap is the planner's kernel
        for rule in (ALWAYS, NCC):
            r = self.add("grassfire", rule, planner_call("grassfire", p, diagonal=rule), ours=True)
            if self.path_note(r, rule, check_cost=False) is not None:
                r.note.append("cost = hops; path legal ✓; stops at the start")
        for rule in (ALWAYS, NCC):
            r = self.add(
                "grassfire sweep",
                rule,
                planner_call("grassfire", p, diagonal=rule, return_field=True),
                ours=True,
            )
            r.note.append("return_field=True")

    def run_floor(self) -> None:
        from bench.floor import Floor
        from bench.planners import Case, Outcome

        for rule, label in ((ALWAYS, "floor BFS"), (NCC, "floor BFS")):
            floor = Floor(self.free, self.bm.goal, no_corner_cutting=rule == NCC)

            def finish(raw, floor=floor) -> Outcome:
                dist, n = raw
                f = floor.unpad(dist)
                return Outcome(
                    cost=float(f[self.bm.start[1], self.bm.start[0]]),
                    expanded=n,
                    field=np.where(f >= 0, f, np.inf).astype(np.float64),
                )

            r = self.add(
                label,
                rule,
                Case(floor.sweep, finish),
                compare=("grassfire sweep", "dijkstra sweep", "heap sweep"),
            )
            r.note.append(
                "plain numba BFS from the goal"
                + (", corners ignored" if rule == ALWAYS else ", no corner cutting")
            )
            floor_out = self.outcomes.get(r.key)
            for name in ("grassfire", "grassfire sweep"):
                ours = self.row((name, rule))
                if ours is None or floor_out is None:
                    continue
                if ours.cost is not None and ours.cost == floor_out.cost:
                    ours.note.append("hops = floor BFS ✓")
                elif ours.cost is not None:
                    self.mismatch(ours, f"hops {ours.cost} != floor BFS {floor_out.cost}")
            sweep = self.outcomes.get(("grassfire sweep", rule))
            if sweep is not None and floor_out is not None:
                if np.array_equal(sweep.field, floor_out.field):
                    self.row(("grassfire sweep", rule)).note.append("field = floor BFS ✓")
                else:
                    diff = int(np.sum(sweep.field != floor_out.field))
                    self.mismatch(
                        self.row(("grassfire sweep", rule)),
                        f"hop field differs from floor BFS in {diff} cells",
                    )

    def run_peers(self) -> None:
        from bench import peers

        bm, free = self.bm, self.free
        ours_always = self.cost_of(("astar", ALWAYS))

        # pyastar2d: diagonal = 1, corner cutting.
        if self._available("pyastar2d"):
            call = peers.pyastar2d_call(free, bm.start, bm.goal)
            r = self.add("pyastar2d", ALWAYS, call, compare=("astar",))
            length = self.path_note(r, ALWAYS, check_cost=False)
            r.note.append("diagonal costs 1: a different problem")
            self.agree(r, ("grassfire", ALWAYS), what="grassfire [always] hops")
            if length is not None and ours_always:
                r.note.append(f"its path {length:.2f} long = ours {_pct(length, ours_always)}")

        if self._available("tcod"):
            call = peers.tcod_simple_call(free, bm.start, bm.goal, 2, 3)
            r = self.add("tcod SimpleGraph 2/3", ALWAYS, call, compare=("astar",))
            length = self.path_note(r, ALWAYS, check_cost=False)
            r.note.append("costs 2/3 (diagonal 1.5): a different problem")
            if length is not None and ours_always:
                r.note.append(f"its path {length:.2f} long = ours {_pct(length, ours_always)}")

            call = peers.tcod_simple_call(free, bm.start, bm.goal, 1000, 1414)
            r = self.add(
                "tcod SimpleGraph 1000/1414",
                ALWAYS,
                call,
                compare=("astar",),
            )
            self._tcod_check(r, ALWAYS)

            call = peers.tcod_custom_ncc_call(free, bm.start, bm.goal)
            r = self.add(
                "tcod CustomGraph 1000/1414",
                NCC,
                call,
                compare=("astar",),
            )
            r.note.append("diagonal edges with a side-cells condition")
            self._tcod_check(r, NCC)

        if self._available("scipy"):
            call = peers.scipy_call(free, bm.start, bm.goal)
            r = self.add(
                "scipy csgraph.dijkstra",
                NCC,
                call,
                compare=("dijkstra sweep", "heap sweep"),
            )
            r.note.append("single source, whole graph (CSR)")
            self.agree(r, ("astar", NCC), what="astar [no_corner_cutting] at the start")
            self._field_check(r, ("dijkstra sweep", NCC))
            self._field_check(r, ("heap sweep", NCC))

        if not bm.small:
            return
        if self._available("pathfinding"):
            call = peers.pathfinding_call(free, bm.start, bm.goal)
            r = self.add("python-pathfinding A*", NCC, call, compare=("astar",))
            self.path_note(r, NCC, check_cost=True)
            r.note.append("only_when_no_obstacle")
            self.agree(r, ("astar", NCC))
        if self._available("networkx"):
            astar, dijkstra = peers.networkx_calls(free, bm.start, bm.goal)
            r = self.add("networkx astar_path", NCC, astar, compare=("astar",))
            self.path_note(r, NCC, check_cost=True)
            self.agree(r, ("astar", NCC))
            r = self.add("networkx dijkstra_path", NCC, dijkstra, compare=("dijkstra",))
            self.path_note(r, NCC, check_cost=True)
            self.agree(r, ("dijkstra", NCC))

    def _available(self, module: str) -> bool:
        try:
            importlib.import_module(module)
        except ImportError:
            self.rows.append(Row(module, "-", note=[f"{module} not installed: skipped"]))
            return False
        return True

    def _tcod_check(self, r: Row, rule: str) -> None:
        """Integer costs 1000/1414: the native cost is the optimum of a slightly cheaper
        diagonal, so it may be below ours by up to ~1.5e-4 relative; the path it returns,
        measured with sqrt 2, may be above ours by as much, never below."""
        length = self.path_note(r, rule, check_cost=False)
        ours = self.cost_of(("astar", rule))
        if length is None or ours is None or r.cost is None:
            return
        native_ok = ours * (1 - REL_INT) - 1e-9 <= r.cost <= ours + 1e-9
        path_ok = ours - 1e-9 <= length <= ours * (1 + REL_INT) + 1e-9
        if native_ok and path_ok:
            r.note.append(
                f"cost ≈ astar [{rule}] ✓ (integer 1000/1414; its path {length:.3f} vs {ours:.3f})"
            )
        else:
            self.mismatch(
                r,
                f"cost {r.cost:.4f}, path length {length:.4f} vs astar [{rule}] "
                f"{ours:.4f} (beyond the integer-cost slack)",
            )

    def _field_check(self, r: Row, ours_key) -> None:
        a = self.outcomes.get(r.key)
        b = self.outcomes.get(ours_key)
        if a is None or b is None:
            return
        fa, fb = a.field, b.field
        reach_a, reach_b = np.isfinite(fa), np.isfinite(fb)
        if not np.array_equal(reach_a, reach_b):
            self.mismatch(
                r,
                f"reachable sets differ in {int(np.sum(reach_a != reach_b))} cells "
                f"from {ours_key[0]}",
            )
            return
        err = float(np.max(np.abs(fa[reach_a] - fb[reach_b]), initial=0.0))
        scale = float(np.max(fa[reach_a], initial=1.0))
        if err <= 1e-9 * max(scale, 1.0):
            r.note.append(f"whole field = {ours_key[0]} ✓ (max |Δ| {err:.1e})")
        else:
            self.mismatch(r, f"distance field differs from {ours_key[0]} by up to {err:.3g}")


def _pct(value: float, ref: float) -> str:
    pct = (value / ref - 1) * 100
    return "+0.00%" if abs(pct) < 0.005 else f"{pct:+.2f}%"


# -- targets -----------------------------------------------------------------------------


@dataclass
class Target:
    text: str
    map: str
    limit: float
    ratios: tuple[float, float] | None  # (ratio of medians, ratio of minimums)

    @property
    def ratio(self) -> float | None:
        return None if self.ratios is None else self.ratios[0]

    @property
    def ratio_min(self) -> float | None:
        return None if self.ratios is None else self.ratios[1]

    @property
    def verdict(self) -> str:
        """On the ratio of medians, the quoted figure."""
        if self.ratio is None or math.isnan(self.ratio):
            return "n/a"
        if self.ratio <= self.limit:
            return "PASS"
        return f"MISS (by {(self.ratio / self.limit - 1) * 100:.0f}%)"


def _ratio(run: MapRun, ours_key, peer_key) -> tuple[float, float] | None:
    a, b = run.row(ours_key), run.row(peer_key)
    if a is None or b is None or not a.times or not b.times:
        return None
    return a.median_ms / b.median_ms, a.min_ms / b.min_ms


def targets(runs: list[MapRun]) -> list[Target]:
    out = []
    by_name = {run.bm.name: run for run in runs}
    for name in ("random1000", "maze1000"):
        run = by_name.get(name)
        if run is None:
            continue
        out.append(
            Target(
                "A* always <= 1.0x pyastar2d (diagonal 1: easier problem)",
                name,
                1.0,
                _ratio(run, ("astar", ALWAYS), ("pyastar2d", ALWAYS)),
            )
        )
        out.append(
            Target(
                "A* always <= 0.35x tcod Pathfinder A* (SimpleGraph 1000/1414)",
                name,
                0.35,
                _ratio(run, ("astar", ALWAYS), ("tcod SimpleGraph 1000/1414", ALWAYS)),
            )
        )
        out.append(
            Target(
                "A* no_corner_cutting <= 0.35x tcod Pathfinder A* (CustomGraph)",
                name,
                0.35,
                _ratio(run, ("astar", NCC), ("tcod CustomGraph 1000/1414", NCC)),
            )
        )
    for name in ("random200", "maze200"):
        run = by_name.get(name)
        if run is None:
            continue
        out.append(
            Target(
                "A* no_corner_cutting <= 0.02x python-pathfinding only_when_no_obstacle",
                name,
                0.02,
                _ratio(run, ("astar", NCC), ("python-pathfinding A*", NCC)),
            )
        )
    for name in ("random1000", "maze1000", "open2000"):
        run = by_name.get(name)
        if run is None:
            continue
        for rule, floor in ((ALWAYS, "floor BFS"), (NCC, "floor BFS")):
            out.append(
                Target(
                    f"Dijkstra full sweep [{rule}] <= 3x BFS floor [{rule}]",
                    name,
                    3.0,
                    _ratio(run, ("dijkstra sweep", rule), (floor, rule)),
                )
            )
        for rule, floor in ((ALWAYS, "floor BFS"), (NCC, "floor BFS")):
            out.append(
                Target(
                    f"grassfire full sweep [{rule}] <= 1.3x BFS floor [{rule}]",
                    name,
                    1.3,
                    _ratio(run, ("grassfire sweep", rule), (floor, rule)),
                )
            )
    return out


# -- printing ----------------------------------------------------------------------------


def _fmt(value: float | None, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, int):
        return f"{value:,}"
    return f"{value:,.{digits}f}"


def print_table(run: MapRun, out) -> None:
    bm = run.bm
    h, w = bm.shape
    out.write(f"\n## {bm.name}: {bm.description}\n")
    out.write(f"   {w}x{h}, {bm.free_fraction:.1%} free, start {bm.start} -> goal {bm.goal}\n\n")
    header = (
        "solver",
        "rule",
        "median ms",
        "min ms",
        "runs",
        "expanded",
        "cost",
        "ours/this",
        "note",
    )
    body = []
    for r in run.rows:
        ratio = ", ".join(f"{name} {x:.3g}x" for name, x in r.ratios)
        body.append(
            (
                ("* " if r.ours else "  ") + r.solver,
                r.rule,
                _fmt(r.median_ms, 3 if r.median_ms < 1 else 2),
                _fmt(r.min_ms, 3 if r.min_ms < 1 else 2),
                r.runs,
                _fmt(r.expanded),
                _fmt(r.cost, 3),
                ratio,
                "; ".join(r.note),
            )
        )
    widths = [max(len(header[i]), *(len(b[i]) for b in body)) for i in range(len(header) - 1)]
    right = {2, 3, 4, 5, 6}

    def line(cells):
        parts = [
            c.rjust(widths[i]) if i in right else c.ljust(widths[i])
            for i, c in enumerate(cells[:-1])
        ]
        return "  ".join(parts) + "  " + cells[-1]

    out.write(line(header) + "\n")
    out.write(line((*("-" * n for n in widths), "-" * 4)) + "\n")
    for b in body:
        out.write(line(b) + "\n")


def print_targets(items: list[Target], out) -> None:
    out.write("\n## targets (ours / peer; PASS/MISS on the ratio of medians)\n\n")
    if not items:
        out.write("(none: the target maps were not in this run)\n")
        return
    wt = max(len(t.text) for t in items)
    wm = max(len(t.map) for t in items)
    out.write(f"{'target'.ljust(wt)}  {'map'.ljust(wm)}  {'median':>8}  {'(min)':>8}  verdict\n")
    for t in items:
        ratio = "-" if t.ratio is None else f"{t.ratio:.3f}x"
        low = "" if t.ratio_min is None else f"({t.ratio_min:.3f}x)"
        out.write(f"{t.text.ljust(wt)}  {t.map.ljust(wm)}  {ratio:>8}  {low:>8}  {t.verdict}\n")
    out.write(
        "\n(min) = ratio of the minimum times: a check on noise, not the quoted figure; when "
        "it and the median ratio fall on different sides of a limit, the verdict is within noise\n"
    )


def write_markdown(runs: list[MapRun], items: list[Target], path: str) -> None:
    """Compact tables (no notes) for bench/README.md."""
    lines = []
    for run in runs:
        lines += [
            f"**{run.bm.name}**: {run.bm.description}; start {run.bm.start}, goal {run.bm.goal}",
            "",
            "| solver | rule | median ms | min ms | expanded | cost | ours/this |",
            "|---|---|--:|--:|--:|--:|---|",
        ]
        for r in run.rows:
            ratio = ", ".join(f"{name} {x:.3g}x" for name, x in r.ratios)
            name = f"**{r.solver}**" if r.ours else r.solver
            lines.append(
                f"| {name} | {r.rule} | {_fmt(r.median_ms, 3 if r.median_ms < 1 else 2)} | "
                f"{_fmt(r.min_ms, 3 if r.min_ms < 1 else 2)} | {_fmt(r.expanded)} | "
                f"{_fmt(r.cost, 3)} | {ratio} |"
            )
        lines.append("")
    lines += [
        "| target | map | ratio of medians | ratio of minimums | verdict |",
        "|---|---|--:|--:|---|",
    ]
    for t in items:
        ratio = "-" if t.ratio is None else f"{t.ratio:.3f}x"
        low = "-" if t.ratio_min is None else f"{t.ratio_min:.3f}x"
        lines.append(f"| {t.text} | {t.map} | {ratio} | {low} | {t.verdict} |")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("\n".join(lines) + "\n")


def _load() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


def header(settings: Settings, out, load_at_start: str) -> None:
    import numba

    from bench import peers

    out.write("# wayplan planner benchmark\n")
    out.write(
        f"python {platform.python_version()}, numpy {np.__version__}, "
        f"numba {numba.__version__}, {os.cpu_count()} CPUs ({platform.machine()}), "
        f"{time.strftime('%Y-%m-%d %H:%M:%S')}, load average {load_at_start} at the start\n"
    )
    out.write("peers: " + ", ".join(f"{k} {v}" for k, v in peers.versions().items()) + "\n")
    out.write(
        f"ms per call: median and min over {settings.repeat} timed samples after two untimed "
        "calls; rows sampled round-robin, gc off; calls under "
        f"{settings.min_sample_s * 1e3:.0f} ms timed in batches ('runs' = samples x batch); "
        f"slow rows stop after {settings.budget_s:.0f} s of timed "
        "work (at least 3 samples)\n"
    )
    out.write(
        "'* ' marks our planners; 'ours/this' = our row's median / this row's median "
        "(same rule); costs in cells (sqrt 2 diagonals unless noted)\n"
    )


# -- main --------------------------------------------------------------------------------


def parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m bench",
        description="Planner benchmark: our grassfire, Dijkstra and A* against pyastar2d, "
        "tcod, python-pathfinding, networkx, scipy and a compiled BFS floor. Subcommands "
        "'http' and 'zenoh' run the transport benchmarks (bench/http_bench.py, "
        "bench/zenoh_bench.py) when present.",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="3 timed runs, slow rows capped at 3 s, Moving AI maps limited to "
        "the three smallest (about a minute)",
    )
    parser.add_argument(
        "--repeat", type=int, default=None, help="timed runs per row (default 5, 3 with --quick)"
    )
    parser.add_argument(
        "--only",
        default=None,
        help="comma-separated substrings; run only maps whose name contains one "
        "(e.g. 'maze', 'random1000,arena')",
    )
    parser.add_argument("--json", metavar="OUT", default=None, help="also write results as JSON")
    parser.add_argument(
        "--markdown", metavar="OUT", default=None, help="also write compact Markdown tables"
    )
    args = parser.parse_args(argv)
    if args.repeat is not None and args.repeat < 1:
        parser.error("--repeat must be >= 1")
    return args


def select_maps(args: argparse.Namespace):
    """(name, factory) of the maps this run uses."""
    from bench import maps

    chosen = maps.catalogue(movingai_limit=3 if args.quick else None)
    if args.only:
        wanted = [w.strip() for w in args.only.split(",") if w.strip()]
        chosen = [(name, make) for name, make in chosen if any(w in name for w in wanted)]
    return chosen


def run_planners(argv: list[str]) -> int:
    args = parse(argv)
    repeat = args.repeat or (3 if args.quick else 5)
    settings = Settings(
        repeat=repeat,
        budget_s=3.0 if args.quick else 10.0,
        min_sample_s=0.01 if args.quick else 0.02,
    )
    out = sys.stdout

    def log(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    t_start = time.perf_counter()
    load_at_start = _load()
    chosen = select_maps(args)
    if not chosen:
        log("no map matches --only")
        return 2
    from bench.planners import warm_up

    log("compiling kernels ...")
    warm_up()
    runs = []
    for _name, make in chosen:
        bm = make()
        log(f"{bm.name} ({bm.shape[1]}x{bm.shape[0]})")
        run = MapRun(bm, settings, log)
        run.run_ours()
        run.run_floor()
        run.run_peers()
        run.time_rows()
        runs.append(run)
        gc.collect()

    header(settings, out, load_at_start)
    for run in runs:
        print_table(run, out)
    items = targets(runs)
    print_targets(items, out)
    mismatches = [m for run in runs for m in run.mismatches]
    out.write("\n## correctness\n\n")
    if mismatches:
        for m in mismatches:
            out.write(f"MISMATCH {m}\n")
    else:
        out.write(
            "every path legal under its rule; every cost agrees with the same-rule "
            "reference (or differs only as its cost model explains)\n"
        )
    out.write(
        f"\ntotal wall time {time.perf_counter() - t_start:.0f} s; load average {_load()} at the "
        f"end, on {os.cpu_count()} CPUs (other work on the machine moves the medians)\n"
    )
    out.flush()

    if args.markdown:
        write_markdown(runs, items, args.markdown)
    if args.json:
        data = {
            "settings": {
                "repeat": settings.repeat,
                "budget_s": settings.budget_s,
                "min_sample_s": settings.min_sample_s,
            },
            "maps": [
                {
                    "name": run.bm.name,
                    "description": run.bm.description,
                    "shape": list(run.bm.shape),
                    "start": list(run.bm.start),
                    "goal": list(run.bm.goal),
                    "rows": [
                        {
                            "solver": r.solver,
                            "rule": r.rule,
                            "ours": r.ours,
                            "median_ms": _json_num(r.median_ms),
                            "min_ms": _json_num(r.min_ms),
                            "times_ms": [t * 1e3 for t in r.times],
                            "expanded": r.expanded,
                            "cost": r.cost,
                            "ratios": dict(r.ratios),
                            "note": r.note,
                        }
                        for r in run.rows
                    ],
                }
                for run in runs
            ],
            "targets": [
                {
                    "target": t.text,
                    "map": t.map,
                    "limit": t.limit,
                    "ratio": t.ratio,
                    "ratio_of_minimums": t.ratio_min,
                    "verdict": t.verdict,
                }
                for t in items
            ],
            "mismatches": mismatches,
        }
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=1)
    return 1 if mismatches else 0


def _json_num(value: float) -> float | None:
    return None if math.isnan(value) else value


def run_subcommand(name: str, argv: list[str]) -> int:
    module_name = SUBCOMMANDS[name]
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name != module_name:
            raise
        print(
            f"python -m bench {name}: {module_name.replace('.', '/')}.py is not there yet",
            file=sys.stderr,
        )
        return 2
    entry = getattr(module, "main", None)
    if entry is None:
        print(f"python -m bench {name}: {module_name} has no main(argv)", file=sys.stderr)
        return 2
    return int(entry(argv) or 0)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in SUBCOMMANDS:
        return run_subcommand(argv[0], argv[1:])
    if argv and argv[0] == "planners":
        argv = argv[1:]
    return run_planners(argv)


if __name__ == "__main__":
    sys.exit(main())
