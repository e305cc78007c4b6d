"""``wayplan sim`` as a user runs it: the simulated robot in one process, ``wayplan
serve`` (HTTP and Zenoh on free ports of 127.0.0.1) in another. In every mode, over
both transports, it reaches the goal on a scene that mode solves, every command it
received is within its limits, no pose it took touches an obstacle, and it exits 0;
its pictures are real PNG and GIF files; a bad argument is one line and exit 2."""

from __future__ import annotations

import contextlib
import json
import math
import os
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
from PIL import Image
from transports.conftest import shared_data_dir
from transports.zenoh_harness import REPO_ROOT, endpoint, free_port

from wayplan.grid import Grid
from wayplan.maps.files import load_map_file
from wayplan.render import palette
from wayplan_sim import collides
from wayplan_sim.mission import CLOSED_LOOP
from wayplan_sim.picture import MAX_FRAMES

from . import scenes

LIMITS = {"max_speed": 0.5, "max_turn": 1.5, "max_accel": 1.0, "max_turn_accel": 3.0}
RADIUS = 0.2  # the closed-loop tests' robot (tests/sim/test_closed_loop.py)
RATE_HZ = 10.0
TOLERANCE = 0.1
EPS = 1e-9
SANDBOX = shared_data_dir() / "rosmaps" / "tb3_sandbox.yaml"
# Across the sandbox's pillars: between two rows of them and round one.
SANDBOX_START, SANDBOX_GOAL = "-1.9,-0.5,0", "0.5,0.5"


def _environment() -> dict[str, str]:
    return {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(REPO_ROOT / "service"), str(REPO_ROOT / "clients")]),
    }


@dataclass(frozen=True)
class Service:
    url: str
    zenoh: str


@pytest.fixture(scope="module")
def service(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Service]:
    """``wayplan serve`` in a child process: HTTP and Zenoh, ready for both."""
    port, zenoh_at = free_port(), endpoint()
    log = (tmp_path_factory.mktemp("sim") / "serve.log").open("wb")
    child = subprocess.Popen(
        [sys.executable, "-m", "wayplan", "serve", "--host", "127.0.0.1", "--port", str(port)],
        env={
            **_environment(),
            "WAYPLAN_ZENOH_LISTEN": zenoh_at,
            "WAYPLAN_REPLICA_ID": "sim-cli",
            "WAYPLAN_WORKERS": "2",
        },
        stdout=log,
        stderr=subprocess.STDOUT,
        cwd=REPO_ROOT,
    )
    url = f"http://127.0.0.1:{port}"
    try:
        _wait_ready(child, url)
        yield Service(url, zenoh_at)
    finally:
        child.terminate()
        try:
            child.wait(timeout=15)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait(timeout=10)
        log.close()


def _wait_ready(child: subprocess.Popen, url: str) -> None:
    import time

    deadline = time.monotonic() + 120
    while True:
        assert child.poll() is None, "the service exited"
        assert time.monotonic() < deadline, "the service never became ready"
        with contextlib.suppress(httpx.TransportError):
            body = httpx.get(f"{url}/readyz", timeout=2.0).json()
            if body.get("ready") and body.get("zenoh") not in ("starting", "disabled"):
                return
        time.sleep(0.1)


def sim(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "wayplan", "sim", *args],
        capture_output=True,
        text=True,
        env=_environment(),
        timeout=timeout,
        cwd=REPO_ROOT,
        check=False,
    )


def _transport(service: Service, transport: str) -> list[str]:
    if transport == "http":
        return ["--transport", "http", "--url", service.url]
    return ["--transport", "zenoh", "--connect", service.zenoh]


def _limit_args() -> list[str]:
    args = ["--radius", str(RADIUS), "--rate", str(RATE_HZ)]
    for name, value in LIMITS.items():
        args += [f"--{name.replace('_', '-')}", str(value)]
    return args


@pytest.fixture(scope="module")
def room_file(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Grid]:
    grid = scenes.room(*scenes.SCENES[0])
    path = tmp_path_factory.mktemp("maps") / "room.json"
    path.write_text(json.dumps(scenes.costmap_spec(grid)))
    return path, grid


@pytest.fixture(scope="module")
def sandbox_grid() -> Grid:
    from wayplan import maps

    return maps.decode_map(load_map_file(SANDBOX), max_cells=10**7)


def drive_and_check(
    tmp_path: Path, grid: Grid, goal: tuple[float, ...], *args: str
) -> tuple[subprocess.CompletedProcess, dict[str, Any]]:
    record = tmp_path / "record.json"
    proc = sim(*args, *_limit_args(), "--speedup", "0", "--record", str(record))
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.startswith("reached"), proc.stdout
    data = json.loads(record.read_text())
    assert data["reached"]
    final = data["poses"][-1]
    assert math.dist(final[:2], goal[:2]) <= TOLERANCE + 1e-6
    commands = np.array(data["commands"]).reshape(-1, 3)
    assert len(commands) > 10
    assert f"commands  {len(commands)} received" in proc.stdout
    v, w = commands[:, 1], commands[:, 2]
    assert (v >= -EPS).all() and (v <= LIMITS["max_speed"] + EPS).all()
    assert (np.abs(w) <= LIMITS["max_turn"] + EPS).all()
    # The robot drove each command as sent (all within limits), so each next command
    # changes the velocity it drives at by at most one period's acceleration.
    dt = 1.0 / RATE_HZ
    assert (np.abs(np.diff(v)) <= LIMITS["max_accel"] * dt + 1e-6).all()
    assert (np.abs(np.diff(w)) <= LIMITS["max_turn_accel"] * dt + 1e-6).all()
    hits = [pose for pose in data["poses"] if collides(grid, tuple(pose), radius=RADIUS)]
    assert not hits, f"{len(hits)} poses collide, the first at {hits[0]}"
    return proc, data


@pytest.mark.parametrize("transport", ["http", "zenoh"])
@pytest.mark.parametrize("mode", CLOSED_LOOP)
def test_each_closed_loop_mode_reaches_the_goal_round_the_obstacle(
    service: Service, room_file, tmp_path: Path, mode: str, transport: str
) -> None:
    path, grid = room_file
    start = ",".join(map(str, scenes.START))
    goal = ",".join(map(str, scenes.GOAL))
    _, data = drive_and_check(
        tmp_path,
        grid,
        scenes.GOAL,
        "--map", str(path), "--start", start, "--goal", goal, "--mode", mode,
        *_transport(service, transport),
    )  # fmt: skip
    # Round the disc at (5, 3) of radius 0.8, not through it.
    beside = [pose for pose in data["poses"] if abs(pose[0] - 5.0) < 0.05]
    assert beside and all(abs(pose[1] - 3.0) > 0.8 for pose in beside)


@pytest.mark.parametrize("transport", ["http", "zenoh"])
@pytest.mark.parametrize("mode", ["follow", "stream"])
def test_follow_and_stream_reach_the_goal_across_the_sandbox(
    service: Service, sandbox_grid: Grid, tmp_path: Path, mode: str, transport: str
) -> None:
    goal = tuple(float(v) for v in SANDBOX_GOAL.split(","))
    proc, data = drive_and_check(
        tmp_path,
        sandbox_grid,
        goal,
        "--map", str(SANDBOX), "--start", SANDBOX_START, "--goal", SANDBOX_GOAL,
        "--mode", mode, *_transport(service, transport),
    )  # fmt: skip
    planned = np.array(data["planned"])
    assert planned.shape[1] == 3 and len(planned) > 10
    assert math.dist(planned[-1][:2], goal) < 1e-6
    driven = float(np.hypot(*np.diff(np.array(data["poses"])[:, :2], axis=0).T).sum())
    assert f"distance  {driven:.2f} m driven" in proc.stdout


def test_stream_replays_the_plans_commands_at_their_times(
    service: Service, sandbox_grid: Grid, tmp_path: Path
) -> None:
    """Paced at the control rate (speed-up 10): one command per period, in order."""
    record = tmp_path / "record.json"
    proc = sim(
        "--map", str(SANDBOX), "--start", SANDBOX_START, "--goal", SANDBOX_GOAL,
        "--mode", "stream", "--url", service.url, "--speedup", "10", "--record", str(record),
        "--quiet",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    data = json.loads(record.read_text())
    t = np.array(data["commands"])[:, 0]
    assert np.allclose(np.diff(t), 1.0 / RATE_HZ)
    simulated = len(t) / RATE_HZ
    # 10 times faster than real time: the drive takes about a tenth of its simulated time.
    assert data["wall_time_s"] >= 0.9 * simulated / 10


def test_pictures_are_real_png_and_gif_files(
    service: Service, sandbox_grid: Grid, tmp_path: Path
) -> None:
    png, gif = tmp_path / "drive.png", tmp_path / "drive.gif"
    proc = sim(
        "--map", str(SANDBOX), "--start", SANDBOX_START, "--goal", SANDBOX_GOAL,
        "--mode", "follow", "--url", service.url, "--speedup", "0",
        "--png", str(png), "--gif", str(gif),
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    with Image.open(png) as picture:
        assert picture.format == "PNG"
        rgb = np.asarray(picture.convert("RGB"))
    assert min(rgb.shape[:2]) >= 256
    colours = {tuple(c) for c in np.unique(rgb.reshape(-1, 3), axis=0).tolist()}
    for colour in (palette.TRAJECTORY_RGB, palette.PATH_RGB, palette.START_RGB):
        assert colour in colours, colour
    with Image.open(gif) as animation:
        assert animation.format == "GIF"
        assert 2 <= animation.n_frames <= MAX_FRAMES
        assert max(animation.size) <= 480
        animation.seek(0)
        first = np.asarray(animation.convert("RGB")).copy()
        animation.seek(animation.n_frames - 1)
        last = np.asarray(animation.convert("RGB"))
    assert (first != last).any()  # the robot moved between the first and the last frame


def test_progress_lines_go_to_stderr_when_it_is_not_a_terminal(service: Service, room_file) -> None:
    path, _ = room_file
    proc = sim(
        "--map", str(path), "--start", "1,3,0", "--goal", "9,3", "--mode", "tangent_bug",
        "--url", service.url, "--speedup", "5", *_limit_args(),
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = proc.stderr.splitlines()
    # About 2 s of wall time at 5 x: a line each second, no carriage returns.
    assert len(lines) >= 2, proc.stderr
    assert all("m to go" in line and "m/s" in line and "tangent_bug" in line for line in lines)
    assert "\r" not in proc.stderr


def test_a_failed_plan_is_a_failure_with_its_reason(service: Service) -> None:
    proc = sim(
        "--map", str(SANDBOX), "--start", SANDBOX_START, "--goal", "0.0,0.0",
        "--mode", "follow", "--url", service.url, "--speedup", "0",
    )  # fmt: skip
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert proc.stdout.startswith("failed    the plan failed: GOAL_OCCUPIED"), proc.stdout


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["--mode", "teleport"], "invalid choice: 'teleport'"),
        (["--start", "1"], "--start: expected X,Y or X,Y,YAW"),
        (["--rate", "0"], "--rate: must be in [1, 50]"),
        (["--max-speed", "fast"], "--max-speed: expected a number"),
        (["--map", "no/such/map.yaml"], "map file 'no/such/map.yaml' does not exist"),
        (["--start", "0.0,0.0,0"], "the start (0, 0) with radius 0.15 m touches an obstacle"),
    ],
)
def test_a_bad_argument_is_one_line_and_exit_2(
    service: Service, args: list[str], says: str
) -> None:
    base = {
        "--map": str(SANDBOX),
        "--start": SANDBOX_START,
        "--goal": SANDBOX_GOAL,
        "--mode": "follow",
        "--url": service.url,
    }
    base.update(dict(zip(args[::2], args[1::2], strict=True)))
    proc = sim(*[part for pair in base.items() for part in pair])
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("wayplan sim: "), proc.stderr
    assert says in lines[0], lines[0]


def test_no_service_is_one_line_and_exit_1() -> None:
    proc = sim(
        "--map", "builtin:demo", "--start", "0.5,0.5", "--goal", "9,1", "--mode", "bug2",
        "--url", f"http://127.0.0.1:{free_port()}", "--timeout", "2",
    )  # fmt: skip
    assert proc.returncode == 1
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("wayplan sim: no service at"), proc.stderr


def test_plan_does_not_load_the_simulator_or_the_transports() -> None:
    code = (
        "import sys\n"
        "from wayplan.cli import main\n"
        "args = ['plan', '--map', 'builtin:demo', '--start', '0.5,0.5', '--goal', '9,1']\n"
        "assert main(args) == 0\n"
        "loaded = [m for m in sys.modules if m.startswith(('wayplan_sim', 'wayplan_client',"
        " 'wayplan.transports', 'zenoh', 'httpx'))]\n"
        "assert not loaded, loaded\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env=_environment(),
        timeout=120,
        cwd=REPO_ROOT,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
