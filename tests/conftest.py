"""Shared test set-up: DDS stays on localhost, each test process gets its own ROS domain."""

import os
from pathlib import Path

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
# A per-process domain id (1..100) so parallel test runs on one machine never see each other.
os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))

# skyeye_core / skyeye_ros come from the editable install (pip install -e '.[ros,test]').
REPO_ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def repo_root() -> Path:
    """Root of the source checkout (configs live in msg_configs/ there)."""
    return REPO_ROOT
