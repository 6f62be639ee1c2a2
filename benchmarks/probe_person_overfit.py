"""Probe (issue 18): can the lite network overfit persons at the lite grid's resolution (1.19 m voxels, 0.149 m BEV
cells, bev_subdiv 8) on four simulated frames that hold them?

The lite profile on a 28.6 m x 28.6 m grid with 352x96 images, AdamW 2e-3, the class-weighted cross-entropy without
OHEM, BEV ground truth of four frames of a SMALL_TOWN drive with >= 15 person cells each; per-class IoU on the same
frames every 50 steps. Usage::

    python benchmarks/probe_person_overfit.py [--seed 7] [--steps 300] [--threads 1]
"""

from __future__ import annotations

import argparse
import time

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

VOXEL_M = 50.0 / 42.0  # the lite grid's voxel
GRID = GridSpec(x_min_m=-12 * VOXEL_M, y_min_m=-4.0, z_min_m=0.0, voxel_m=VOXEL_M, num_x=24, num_y=6, num_z=24,
                bev_subdiv=8)
IMAGE_WH = (352, 96)
PERSON, CAR = BEV_CLASSES.index("person"), BEV_CLASSES.index("car")


def frames_with_persons(seed: int, n: int = 4, min_cells: int = 15):
    """(image (n, 3, H, W) in [0, 1], K (n, 3, 3), BEV GT (n, Z, X) long) of frames with >= ``min_cells`` persons."""
    drive = simulate_drive(seed, 120, IMAGE_WH, config=SMALL_TOWN, grid=GRID)
    imgs, labels = [], []
    for i in range(0, 120, 2):
        fr = drive.render(i)
        if int((fr.bev_gt == PERSON).sum()) >= min_cells:
            imgs.append(fr.rgb)
            labels.append(fr.bev_gt)
        if len(imgs) == n:
            break
    if len(imgs) < n:
        raise SystemExit(f"probe_person_overfit.py: town seed {seed}: only {len(imgs)} frames with persons")
    image = torch.from_numpy(np.stack(imgs)).permute(0, 3, 1, 2).float() / 255.0
    K = torch.from_numpy(np.repeat(drive.K[None].astype(np.float32), n, axis=0))
    return image, K, torch.from_numpy(np.stack(labels).astype(np.int64))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    d = profile_to_dict(load_profile("lite"))
    d.update(name="probe", image_wh=list(IMAGE_WH), grid=GRID.to_dict())
    d["lifting"]["depth_bins"] = GRID.num_z
    image, K, gt = frames_with_persons(args.seed)
    print("person cells per frame", [int((g == PERSON).sum()) for g in gt], "car", [int((g == CAR).sum()) for g in gt])
    torch.manual_seed(0)
    net = SkyEyeNet(profile_from_dict(d))
    opt = torch.optim.AdamW([p for p in net.parameters() if p.requires_grad], lr=2e-3, weight_decay=1e-4)
    t0 = time.perf_counter()
    for step in range(1, args.steps + 1):
        net.train()
        loss = ohem_cross_entropy(net(image, K, heads=("bev",)).bev_logits, gt, BEV_WEIGHTS, ohem=1.0)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        if step % 50 == 0:
            net.eval()
            with torch.no_grad():
                pred = net(image, K, heads=("bev",)).bev_logits.argmax(1).numpy()
            cm, missed = confusion_matrix(gt.numpy(), pred, len(BEV_CLASSES))
            iou = 100.0 * iou_from_confusion(cm, missed)
            print(f"step {step} loss {loss.item():.3f} person {iou[PERSON]:.1f} car {iou[CAR]:.1f} road {iou[0]:.1f} "
                  f"cells predicted person {int((pred == PERSON).sum())} ({time.perf_counter() - t0:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
