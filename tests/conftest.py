"""Fixtures shared by the whole suite: the shared data folder, one engine, hypothesis profiles."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from wayplan.engine import Engine
from wayplan.settings import WayplanSettings

REPO_ROOT = Path(__file__).resolve().parents[1]

# Deterministic by default: every run draws the same examples, so a failure is reproducible
# and CI never flakes. HYPOTHESIS_PROFILE=explore searches afresh (and more) on demand.
settings.register_profile(
    "wayplan",
    derandomize=True,
    database=None,
    deadline=None,  # the first call of a kernel may load or compile it
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "explore",
    derandomize=False,
    deadline=None,
    max_examples=1000,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "wayplan"))


def shared_data_dir() -> Path:
    """``../shared/data`` next to the repository, or ``$WAYPLAN_SHARED_DATA``."""
    env = os.environ.get("WAYPLAN_SHARED_DATA")
    return Path(env) if env else REPO_ROOT.parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    path = shared_data_dir()
    if not (path / "movingai").is_dir() or not (path / "rosmaps").is_dir():
        pytest.fail(f"shared map data not found at {path} (set WAYPLAN_SHARED_DATA)")
    return path


@pytest.fixture(scope="session")
def movingai_dir(shared_data: Path) -> Path:
    return shared_data / "movingai"


@pytest.fixture(scope="session")
def rosmaps_dir(shared_data: Path) -> Path:
    return shared_data / "rosmaps"


@pytest.fixture(scope="session")
def wayplan_settings() -> WayplanSettings:
    return WayplanSettings(zenoh_enabled=False)


@pytest.fixture(scope="session")
def engine(wayplan_settings: WayplanSettings) -> Engine:
    """One engine for the session: it is stateless apart from its settings."""
    return Engine(wayplan_settings)
