"""``python -m bench startup``: one whole ``wayplan plan`` as a user runs it, interpreter
start to exit, on a 1000 x 1000 map_server map (YAML and PGM, random obstacles).

    python -m bench startup [--repeat N] [--size N]

Each sample is ``python -m wayplan plan --map FILE.yaml --start-cell .. --goal-cell ..``
in a fresh process, with this checkout on its path and the numba cache already filled
(one run before the samples). Reported: the median, minimum and maximum wall time, the
median CPU time (user + system) of the child, and the load average, since on the shared
2-core machine wall time includes waiting for a core. Target (issue 8): <= 0.8 s wall.

The checkout's modules are byte-compiled first, as an installed package's are (pip
compiles a wheel's, ``make`` the checkout's): with ``PYTHONDONTWRITEBYTECODE`` set, which
is reported, Python would otherwise compile every module of the service from source in
every run. ``--from-source`` skips that step (bytecode an earlier run compiled is still
read: delete the checkout's ``*.pyc`` to measure compiling from source).
"""

from __future__ import annotations

import argparse
import compileall
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench import maps
from bench.transport import ROOT, child_env
from wayplan.grid import LETHAL

TARGET_S = 0.8


def write_map_server(directory: Path, bench_map: maps.BenchMap) -> Path:
    """``bench_map`` as a map_server YAML and binary PGM (lethal black, free white; image
    row 0 is the map's top, so grid row 0 is the PGM's last row)."""
    height, width = bench_map.shape
    pixels = np.where(bench_map.cost[::-1] == LETHAL, 0, 254).astype(np.uint8)
    (directory / "map.pgm").write_bytes(f"P5 {width} {height} 255\n".encode() + pixels.tobytes())
    yaml = directory / "map.yaml"
    yaml.write_text(
        "image: map.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.25\n"
    )
    return yaml


def _run(command: list[str], env: dict[str, str]) -> tuple[float, float]:
    """Wall and CPU seconds of one child run; raises if it did not find a path."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    done = subprocess.run(command, env=env, capture_output=True, timeout=300, check=False)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        tail = done.stderr[-300:].decode(errors="replace")
        raise RuntimeError(f"wayplan plan exited {done.returncode}: {tail}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def _load() -> str:
    return " ".join(Path("/proc/loadavg").read_text().split()[:3])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench startup", description=__doc__)
    parser.add_argument("--repeat", type=int, default=9)
    parser.add_argument("--size", type=int, default=1000, help="map side in cells")
    parser.add_argument(
        "--from-source",
        action="store_true",
        help="do not byte-compile the checkout first (see above)",
    )
    args = parser.parse_args(argv)
    if not args.from_source:
        for tree in ("service", "clients"):
            compileall.compile_dir(ROOT / tree, quiet=1)

    bench_map = maps.random_map(args.size)
    with tempfile.TemporaryDirectory() as tmp:
        yaml = write_map_server(Path(tmp), bench_map)
        command = [
            sys.executable,
            "-m",
            "wayplan",
            "plan",
            "--map",
            str(yaml),
            "--start-cell",
            f"{bench_map.start[0]},{bench_map.start[1]}",
            "--goal-cell",
            f"{bench_map.goal[0]},{bench_map.goal[1]}",
        ]
        env = child_env()
        load_before = _load()
        _run(command, env)  # fills the numba cache (and the page cache) if needed
        samples = [_run(command, env) for _ in range(args.repeat)]
    walls, cpus = [s[0] for s in samples], [s[1] for s in samples]
    median = statistics.median(walls)
    print(
        f"wayplan plan on {bench_map.name} (map_server YAML + PGM), {args.repeat} runs: "
        f"wall median {median:.3f} s (min {min(walls):.3f}, max {max(walls):.3f}), "
        f"cpu median {statistics.median(cpus):.3f} s; load average {load_before} before, "
        f"{_load()} after; PYTHONDONTWRITEBYTECODE="
        f"{os.environ.get('PYTHONDONTWRITEBYTECODE', '') or 'unset'}, bytecode "
        f"{'not compiled first' if args.from_source else 'compiled first'}; target wall <= "
        f"{TARGET_S:g} s: {'PASS' if median <= TARGET_S else 'MISS'}"
    )
    return 0 if median <= TARGET_S else 1


if __name__ == "__main__":
    raise SystemExit(main())
