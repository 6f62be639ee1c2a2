"""Pseudolabels on a short synthetic drive with GT depth: quality against the exact BEV ground truth.

Thresholds were set from measurement with a margin for changes in the sim (measured 2026-12-12: road 96.5,
sidewalk 99.1, building 73.0, car 76.2 IoU, coverage 0.32); chance level for a class is about its share of the
labelled cells (road ~0.3, sidewalk ~0.3, building ~0.2).
"""

import cv2
import numpy as np
import pytest
from pl_sim_extract import write_sim_extract

from skyeye_core.classes import IGNORE_ID, bev_id, fv_id
from skyeye_core.data import Extract
from skyeye_core.data.files import read_label_png
from skyeye_core.geometry import PAPER_GRID, inv_T, transform_points
from skyeye_core.pseudolabels.accumulate import levelled_T_grid_cam
from skyeye_core.pseudolabels.runner import pseudolabel
from skyeye_core.sim import SMALL_TOWN, generate_world

SEED, FRAMES, T0 = 3, 20, 4  # a street with cars parked on both sides


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = write_sim_extract(tmp_path_factory.mktemp("plsim") / "drive", SEED, FRAMES, (704, 188), PAPER_GRID)
    return d, pseudolabel(d, depth="gt", progress=False)


def test_static_classes_match_the_ground_truth(run):
    _, rep = run
    q = rep["quality"]
    assert q["evaluated_frames"] == FRAMES
    assert q["iou"]["road"] > 85 and q["iou"]["sidewalk"] > 85 and q["iou"]["building"] > 50
    assert q["iou"]["car"] > 45
    assert q["coverage"] > 0.25


def test_pngs_have_the_grid_shape_and_only_valid_ids(run):
    d, _ = run
    ex = Extract(d)
    for f in ex.frames:
        pic = read_label_png(ex.path("pseudolabels", f.index))
        assert pic.shape == PAPER_GRID.bev_shape_zx
        assert set(np.unique(pic).tolist()) <= set(range(8)) | {IGNORE_ID}


def test_parked_car_is_covered_by_a_box_of_plausible_size_and_heading(run):
    d, _ = run
    ex = Extract(d)
    world = generate_world(SEED, SMALL_TOWN)
    fp = world.static_footprints
    T_grid_odom = levelled_T_grid_cam(ex.frames[T0].T_odom_cam) @ inv_T(ex.frames[T0].T_odom_cam)
    cars = np.flatnonzero(fp.fv_class == fv_id("car"))
    c = transform_points(T_grid_odom, np.c_[fp.center[cars], np.zeros(len(cars))])
    near = np.flatnonzero((c[:, 2] > 8) & (c[:, 2] < 20) & (np.abs(c[:, 0]) < 6))
    assert len(near), "the drive no longer passes a parked car: pick another seed/frame"
    j = cars[near[np.argmin(c[near, 2])]]
    heading_dir = T_grid_odom[:3, :3] @ [np.cos(fp.yaw[j]), np.sin(fp.yaw[j]), 0.0]
    gt_heading = np.arctan2(heading_dir[2], heading_dir[0])
    # its footprint cells in the BEV ground truth
    gt = ex.bev_gt(T0)
    cz, cx = c[near[np.argmin(c[near, 2])], 2], c[near[np.argmin(c[near, 2])], 0]
    iz, ix, _ = PAPER_GRID.bev_cell_of(np.array([cx]), np.array([cz]))
    n, lab = cv2.connectedComponents((gt == bev_id("car")).astype(np.uint8))
    foot = lab == lab[iz[0], ix[0]]
    assert lab[iz[0], ix[0]] > 0 and 800 < foot.sum() < 2500
    pl = ex.pseudolabel(T0)
    assert (pl[foot] == bev_id("car")).mean() > 0.6  # most of the car is labelled car
    n, plab = cv2.connectedComponents((pl == bev_id("car")).astype(np.uint8))
    k = np.bincount(plab[foot], minlength=n)[1:].argmax() + 1
    zz, xx = np.nonzero(plab == k)
    (_, _), (w, h), ang = cv2.minAreaRect(np.c_[xx, zz].astype(np.float32))
    cell = PAPER_GRID.bev_cell_m
    length, width = max(w, h) * cell, min(w, h) * cell
    assert 3.5 - 0.2 <= length <= 5.5 + 0.2 and 1.5 - 0.2 <= width <= 2.2 + 0.2
    long_axis = np.deg2rad(ang) if w >= h else np.deg2rad(ang + 90)
    dh = (long_axis - gt_heading + np.pi / 2) % np.pi - np.pi / 2
    assert abs(np.rad2deg(dh)) < 15
