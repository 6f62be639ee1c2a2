"""Semantic mask and ground-plane term of the depth loss: known-answer image pairs."""

from __future__ import annotations

import numpy as np
import torch

from skyeye_core.classes import FV_CLASSES
from skyeye_core.depth.config import LossConfig
from skyeye_core.depth.dataset import flip_batch, static_mask
from skyeye_core.depth.losses import depth_loss, ground_plane_loss

CAR, ROAD = FV_CLASSES.index("car"), FV_CLASSES.index("road")
W, H, F_PX, Z_M, TX_M = 64, 32, 100.0, 10.0, 0.5  # a fronto-parallel plane 10 m away, camera moved 0.5 m: 5 px


def _pair():
    """Target and source of a textured plane at Z_M; the source is the target shifted by exactly 5 px (the static
    world seen after the camera moved), except on the car, whose pixels changed (it moved)."""
    rng = np.random.default_rng(0)
    tex = rng.random((3, H, W + 10)).astype(np.float32)
    target = tex[:, :, 5:5 + W]
    source = tex[:, :, 10:10 + W].copy()  # u_source = u_target - 5 for this pose (checked below by the zero loss)
    labels = np.full((H, W), ROAD, np.uint8)
    labels[10:22, 20:34] = CAR
    source[:, 10:22, 15:29] = rng.random((3, 12, 14))  # the car's pixels, where the warp looks for them, changed
    K = torch.tensor([[F_PX, 0, W / 2], [0, F_PX, H / 2], [0, 0, 1]], dtype=torch.float32)[None]
    T = torch.eye(4)[None, None].clone()
    T[0, 0, 0, 3] = -TX_M  # T_src_tgt: a target point is 0.5 m further left in the source camera
    return (torch.from_numpy(target)[None], torch.from_numpy(source)[None, None], K, T,
            torch.from_numpy(labels)[None])


def _loss(mask):
    target, sources, K, T, _ = _pair()
    cfg = LossConfig(source_offsets=(1,), automask=False, smoothness_weight=0.0, full_res_scales=False)
    sig = {0: torch.zeros(1, 1, H, W)}
    loss, _ = depth_loss(sig, lambda s: torch.full_like(s, Z_M), target, sources, K, T, cfg, photo_mask=mask)
    return float(loss)


def test_semantic_mask_removes_the_moving_car_from_the_photometric_loss():
    *_, labels = _pair()
    mask = static_mask(labels, dilate_px=1)
    assert not mask[0, 0, 10:22, 20:34].any() and not mask[0, 0, 9, 20] and mask[0, 0, 5, 5]
    # the warp leaves the image on the left 5 columns: leave them out too, so only the car can violate
    valid = torch.ones_like(mask)
    valid[..., :6] = False
    # at the true depth: zero error on every static pixel, a large one on the car
    assert _loss(mask & valid) < 1e-4
    assert _loss(valid) > 0.02


def test_ground_plane_term_is_zero_at_the_geometric_depth_and_grows_with_the_error():
    geo = torch.zeros(1, 1, 4, 4)
    geo[..., 2:, :] = 8.0  # road rows
    d = torch.full((1, 1, 4, 4), 8.0)
    assert float(ground_plane_loss(d, geo)) == 0.0
    d2 = d.clone()
    d2[..., 3, :] = 16.0  # half the road pixels twice too far: mean |log 2| / 2
    assert abs(float(ground_plane_loss(d2, geo)) - np.log(2) / 2) < 1e-6
    d3 = d.clone()
    d3[..., :2, :] = 100.0  # pixels without geometry do not count
    assert float(ground_plane_loss(d3, geo)) == 0.0


def test_flip_mirrors_labels_and_geometric_depth():
    *_, labels = _pair()
    geo = torch.arange(W, dtype=torch.float32).expand(1, 1, H, W).clone()
    b = {"target": torch.zeros(1, 3, H, W), "sources": torch.zeros(1, 1, 3, H, W), "K": torch.eye(3)[None],
         "T_src_tgt": torch.eye(4)[None, None], "labels": labels, "geo": geo}
    out = flip_batch(b, torch.tensor([True]))
    assert out["labels"][0, 15, W - 1 - 25] == CAR and out["geo"][0, 0, 0, 0] == W - 1
