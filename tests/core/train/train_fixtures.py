"""Tiny profile, tiny extracts and a tiny train config for the training tests (seconds each)."""

from __future__ import annotations

from pathlib import Path

import yaml

from skyeye_core.data.files import read_label_png, write_label_png
from skyeye_core.geometry import GridSpec
from skyeye_core.sim import SMALL_TOWN

# 12 x 4 x 10 voxels of 2 m in front of the camera (symmetric in x: the flip keeps cells); BEV 2x2 cells per voxel.
TINY_GRID = GridSpec(x_min_m=-12.0, y_min_m=-6.0, z_min_m=0.0, voxel_m=2.0, num_x=12, num_y=4, num_z=10, bev_subdiv=2)
TINY_WH = (192, 64)  # the simulator keeps the 1408x376 aspect within 1.5x

TINY_PROFILE = {
    "name": "tiny", "image_wh": list(TINY_WH), "grid": TINY_GRID.to_dict(),
    "encoder": {"backbone": "mobilenet_v3_small", "neck_channels": 16, "fusion_channels": 8, "out_channels": 8},
    "lifting": {"depth_bins": 10, "depth_hidden": 8, "conv3d_channels": [8, 8], "sampler": "separable"},
}

# fast, deterministic settings; steps given per test
TINY_TRAIN = {"steps": 4, "batch_size": 2, "lr": 0.02, "lr_explicit": 0.02, "log_every": 1, "checkpoint_every": 2,
              "keep_checkpoints": 0, "num_threads": 1, "precision": "fp32", "fv_loss_stride": 2, "device": "cpu"}


def write_tiny_profile(tmp: Path) -> Path:
    path = Path(tmp) / "tiny.yaml"
    path.write_text(yaml.safe_dump(TINY_PROFILE))
    return path


def write_tiny_extract(out: Path, seed: int = 3, frames: int = 16, pseudolabels: bool = True) -> Path:
    """A simulated drive on the tiny grid; ``pseudolabels/`` = bev_gt with the far half unknown."""
    from tests.core.pseudolabels.pl_sim_extract import write_sim_extract

    path = write_sim_extract(out, seed, frames, image_wh=TINY_WH, grid=TINY_GRID, config=SMALL_TOWN)
    if pseudolabels:
        (path / "pseudolabels").mkdir(exist_ok=True)
        for f in sorted((path / "bev_gt").glob("*.png")):
            pic = read_label_png(f).copy()
            pic[: pic.shape[0] // 2] = 255  # picture view: top rows = far
            write_label_png(path / "pseudolabels" / f.name, pic)
    return path
