"""Fixtures of the replay tests: tiny simulated bags, a cached lite random-init export, known-answer models.

The lite export takes ~40 s here, so it is cached in pytest's cache directory under a key made of the
model/export sources (exported again only when they change), in a child process so torch stays out of the
test process; the key and directory are those of tests/ros/node/test_node_lite.py, so both share one file. Known-answer models (constant output) come from the node tests' ``node_models``.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "node"))

from replay_helpers import BAG_WH  # noqa: E402

EXPORT_SOURCES = ("skyeye_core/model", "skyeye_core/export", "skyeye_core/profiles", "skyeye_core/geometry")


def _lite_export(repo_root: Path, cache_dir: Path) -> Path:
    h = hashlib.sha256()
    for rel in EXPORT_SOURCES:
        for f in sorted((repo_root / rel).rglob("*")):
            if f.suffix in (".py", ".yaml") and f.is_file():
                h.update(str(f.relative_to(repo_root)).encode())
                h.update(f.read_bytes())
    path = cache_dir / f"lite-random-{h.hexdigest()[:16]}.onnx"
    if not path.exists():
        for old in cache_dir.glob("lite-random-*.onnx"):
            old.unlink()
        code = ("import torch; torch.set_num_threads(1); from skyeye_core.export.onnx_export import export; "
                f"export(None, {str(path)!r}, profile='lite', random_init=True)")
        res = subprocess.run([sys.executable, "-c", code], cwd=repo_root, env=dict(os.environ, OMP_NUM_THREADS="1"),
                             capture_output=True, text=True, timeout=600)
        assert res.returncode == 0 and path.exists(), res.stderr[-3000:]
    return path


@pytest.fixture(scope="session")
def lite_model(request, repo_root) -> Path:
    """``export(None, out, profile="lite", random_init=True)``, cached across sessions."""
    pytest.importorskip("skyeye_core.export.onnx_export")
    return _lite_export(repo_root, Path(request.config.cache.mkdir("skyeye_node_lite_model")))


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
