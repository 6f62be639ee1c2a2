"""Fixtures of the replay tests: tiny simulated bags, a cached lite random-init export, known-answer models.

The lite export takes ~40 s here, so it is cached in pytest's cache directory under a key made of the
model/export sources (exported again only when they change), in a child process so torch stays out of the
test process; the key and directory are those of tests/ros/node/lite_export.py, shared with the node tests. Known-answer models (constant output) come from the node tests' ``node_models``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "node"))

from lite_export import CACHE_NAME, lite_model_path  # noqa: E402
from replay_helpers import BAG_WH  # noqa: E402


@pytest.fixture(scope="session")
def lite_model(request, repo_root) -> Path:
    """``export(None, out, profile="lite", random_init=True)``, cached across sessions."""
    pytest.importorskip("skyeye_core.export.onnx_export")
    return lite_model_path(repo_root, Path(request.config.cache.mkdir(CACHE_NAME)))


@pytest.fixture(scope="session")
def tiny_bag(tmp_path_factory) -> Path:
    """4 simulated frames at 352x96 (raw rgb8) with every DESIGN topic; BEV GT on the paper grid."""
    from skyeye_ros.sim_record import record_drive

    bag = tmp_path_factory.mktemp("replay_bags") / "tiny"
    record_drive(bag, 4, BAG_WH, seed=3)
    return bag


@pytest.fixture(scope="session")
def known_lite_model(tmp_path_factory) -> Path:
    """Constant-output model on the lite grid with the bag's input size (fast: no network)."""
    from node_models import make_known_model

    from skyeye_core.geometry import LITE_GRID

    return make_known_model(tmp_path_factory.mktemp("replay_models") / "known_lite.onnx", grid=LITE_GRID,
                            image_wh=BAG_WH, camera_height_m=1.55)
