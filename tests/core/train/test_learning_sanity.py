"""Learning sanity (issue 18): the lite network overfits a few frames, cars included, in a bounded number of steps (100).

The lite profile's architecture (ImageNet EfficientNet-Lite0, FPN + fusion, lifting, BEV decoder) on a small
image and a small grid, trained with the lite optimiser (AdamW) on the BEV ground truth of four frames of a
simulated drive with parked and moving cars. A network or training bug that leaves the model at the class
prior (the second wave's OHEM-from-step-one, BN statistics, a head too coarse for cars) fails here within a
minute instead of after an hour of training.
"""

from __future__ import annotations

import copy

import numpy as np
import torch

from skyeye_core.classes import BEV_CLASSES
from skyeye_core.evaluate.confusion import confusion_matrix, iou_from_confusion
from skyeye_core.geometry import GridSpec
from skyeye_core.model.config import load_profile, profile_from_dict, profile_to_dict
from skyeye_core.model.skyeye import SkyEyeNet
from skyeye_core.sim import SMALL_TOWN, simulate_drive
from skyeye_core.train.losses import ohem_cross_entropy
from skyeye_core.train.steps import BEV_WEIGHTS

# 24 m x 24 m in front of the camera, 1 m voxels, 0.25 m BEV cells (the lite grid's decoder needs bev_subdiv 4k)
SANITY_GRID = GridSpec(x_min_m=-12.0, y_min_m=-4.0, z_min_m=0.0, voxel_m=1.0, num_x=24, num_y=6, num_z=24, bev_subdiv=4)
SANITY_WH = (256, 96)
CAR = BEV_CLASSES.index("car")
ROAD = BEV_CLASSES.index("road")


def _sanity_profile():
    d = profile_to_dict(load_profile("lite"))
    d.update(name="sanity", image_wh=list(SANITY_WH), grid=SANITY_GRID.to_dict())
    d["lifting"]["depth_bins"] = SANITY_GRID.num_z
    return profile_from_dict(d)


def _frames_with_cars(n: int = 4):
    """``n`` frames (image (n, 3, H, W) in [0, 1], K (n, 3, 3), BEV GT (n, Z, X) long) each with >= 40 car cells."""
    drive = simulate_drive(7, 60, SANITY_WH, config=SMALL_TOWN, grid=SANITY_GRID)
    imgs, labels = [], []
    for i in range(0, 60, 3):
        fr = drive.render(i)
        if int((fr.bev_gt == CAR).sum()) >= 40:
            imgs.append(fr.rgb)
            labels.append(fr.bev_gt)
        if len(imgs) == n:
            break
    assert len(imgs) == n, "the sanity drive must have cars in front of the camera"
    image = torch.from_numpy(np.stack(imgs)).permute(0, 3, 1, 2).float() / 255.0
    K = torch.from_numpy(np.repeat(drive.K[None].astype(np.float32), n, axis=0))
    return image, K, torch.from_numpy(np.stack(labels).astype(np.int64))


def _miou_per_class(net: SkyEyeNet, image, K, gt) -> np.ndarray:
    net.eval()
    with torch.no_grad():
        pred = net(image, K, heads=("bev",)).bev_logits.argmax(1).numpy()
    cm, missed = confusion_matrix(gt.numpy(), pred, len(BEV_CLASSES))
    return 100.0 * iou_from_confusion(cm, missed)


def test_lite_network_overfits_four_frames_cars_included():
    torch.manual_seed(0)
    torch.set_num_threads(2)
    cfg = _sanity_profile()
    net = SkyEyeNet(cfg)
    image, K, gt = _frames_with_cars()
    before = _miou_per_class(copy.deepcopy(net), image, K, gt)
    opt = torch.optim.AdamW([p for p in net.parameters() if p.requires_grad], lr=2e-3, weight_decay=1e-4)
    for _ in range(100):
        net.train()
        logits = net(image, K, heads=("bev",)).bev_logits
        loss = ohem_cross_entropy(logits, gt, BEV_WEIGHTS, ohem=1.0)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    after = _miou_per_class(net, image, K, gt)
    # measured here (seed 0): road 97.5, car 64.1 after 100 steps (car 0.0 after 80: cars come last)
    assert after[ROAD] >= 90.0, f"road IoU {after[ROAD]:.1f} on memorised frames (before training {before[ROAD]:.1f})"
    assert after[CAR] >= 40.0, f"car IoU {after[CAR]:.1f} on memorised frames (before training {before[CAR]:.1f})"
