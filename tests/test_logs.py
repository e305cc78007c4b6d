"""Structured logs: JSON lines written by a background thread, nothing lost at exit."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

PROGRAM = """
import logging
from wayplan.logs import configure_logging, log_fields
from wayplan.settings import WayplanSettings

configure_logging(WayplanSettings(zenoh_enabled=False))
log = logging.getLogger("wayplan.test")
for i in range(500):
    log_fields(log, logging.INFO, {"request_id": f"r{i}", "status": "SUCCEEDED"})
log_fields(log, logging.DEBUG, {"request_id": "hidden"})
try:
    raise ValueError("boom")
except ValueError:
    log.exception("it failed for %s", "r-bad")
"""


def test_every_line_is_json_and_reaches_stderr_by_exit() -> None:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "service")])}
    done = subprocess.run(
        [sys.executable, "-c", PROGRAM], env=env, capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0, done.stderr
    lines = [json.loads(line) for line in done.stderr.splitlines()]
    fields = [line for line in lines if "request_id" in line]
    assert [line["request_id"] for line in fields] == [f"r{i}" for i in range(500)]
    assert all(line["level"] == "INFO" and line["logger"] == "wayplan.test" for line in fields)
    (error,) = [line for line in lines if line["level"] == "ERROR"]
    assert error["msg"] == "it failed for r-bad"
    assert "ValueError: boom" in error["exc"] and "Traceback" in error["exc"]
