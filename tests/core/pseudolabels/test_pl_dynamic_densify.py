"""Dynamic consistency filter and static densification: known-answer tests."""

import numpy as np

from skyeye_core.classes import BEV_STATIC, IGNORE_ID, bev_id, fv_id
from skyeye_core.geometry import PAPER_GRID, make_K, make_T
from skyeye_core.pseudolabels.accumulate import T_cam0_cami, accumulate, frame_cloud
from skyeye_core.pseudolabels.densify import close_fill, majority_labels, vote_counts
from skyeye_core.pseudolabels.dynamic_filter import dynamic_consistency_mask

K = make_K(200.0, 200.0, 100.0, 50.0)
HW = (100, 200)
CAM_H = 1.55


def render(cam_z, car_x):
    """FV labels and depth of a camera at world (0, 0, cam_z) (axes = world axes) over flat road, with the
    rear face of a car (x in car_x, 0.05..1.55 m below the camera, world z = 15 m)."""
    v, u = np.mgrid[0 : HW[0], 0 : HW[1]].astype(np.float64)
    rx, ry = (u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1]
    lab = np.full(HW, fv_id("sky"), np.uint8)
    depth = np.zeros(HW, np.float32)
    with np.errstate(divide="ignore"):
        dg = np.where(ry > 1e-6, CAM_H / ry, 0.0)
    road = dg > 0
    lab[road], depth[road] = fv_id("road"), dg[road]
    dc = 15.0 - cam_z
    x, y = rx * dc, ry * dc
    car = (x >= car_x[0]) & (x <= car_x[1]) & (y >= 0.05) & (y <= CAM_H) & (dc < np.where(road, dg, np.inf))
    lab[car], depth[car] = fv_id("car"), dc
    return lab, depth


def test_moving_car_points_from_other_frames_are_removed_parked_car_kept():
    T0 = make_T(np.eye(3), [0, 0, 0.0])
    Ti = make_T(np.eye(3), [0, 0, 3.0])  # 3 m further along
    lab0, d0 = render(0.0, (-1.0, 1.0))
    lab_moved, d_moved = render(3.0, (2.0, 4.0))  # the car drove 3 m to the right meanwhile
    lab_parked, d_parked = render(3.0, (-1.0, 1.0))
    clouds = [frame_cloud(l, d, K, voxel_m=0.05, ground_filter=False) for l, d in ((lab0, d0), (lab_moved, d_moved), (lab_parked, d_parked))]
    Ts = [T_cam0_cami(T0, T0), T_cam0_cami(T0, Ti), T_cam0_cami(T0, Ti)]
    moved = accumulate([clouds[1]], [Ts[1]])
    is_car = moved.bev_ids == bev_id("car")
    assert is_car.sum() > 50
    keep = dynamic_consistency_mask(moved.points, moved.bev_ids, lab0, K)
    assert not keep[is_car].any()  # every point of the moved car is gone
    assert keep[~is_car].all()  # static points are untouched
    parked = accumulate([clouds[2]], [Ts[2]])
    pc = parked.bev_ids == bev_id("car")
    keep_p = dynamic_consistency_mask(parked.points, parked.bev_ids, lab0, K)
    assert keep_p[pc].mean() > 0.95  # the parked car seen from 3 m closer agrees with t0


def test_depth_consistency_option_rejects_points_behind_the_t0_surface():
    lab0, d0 = render(0.0, (-1.0, 1.0))
    pts = np.array([[0.0, 1.0, 15.0], [0.0, 1.0, 18.0]], np.float32)  # on the car face; 3 m behind it
    ids = np.full(2, bev_id("car"), np.uint8)
    assert dynamic_consistency_mask(pts, ids, lab0, K).tolist() == [True, True]
    assert dynamic_consistency_mask(pts, ids, lab0, K, depth0_m=d0, depth_rel=0.1).tolist() == [True, False]


def test_majority_vote_and_priority_tie_break():
    votes = np.zeros((4, 1, 3), np.int64)
    road, sidewalk, building = (BEV_STATIC.index(bev_id(n)) for n in ("road", "sidewalk", "building"))
    votes[road, 0, 0] = 3
    votes[sidewalk, 0, 0] = 1  # road wins by votes
    votes[road, 0, 1] = 2
    votes[building, 0, 1] = 2  # tie: building beats road
    prio = tuple(bev_id(n) for n in ("building", "sidewalk", "terrain", "road"))
    out = majority_labels(votes, BEV_STATIC, prio)
    assert out.tolist() == [[bev_id("road"), bev_id("building"), IGNORE_ID]]


def test_closing_fills_empty_cells_only():
    lab = np.full((20, 20), IGNORE_ID, np.uint8)
    lab[5:15, 5:15:2] = bev_id("road")  # road with 1-cell gaps
    lab[10, 6] = bev_id("sidewalk")  # an observed sidewalk cell inside a gap
    prio = tuple(bev_id(n) for n in ("building", "sidewalk", "terrain", "road"))
    out = close_fill(lab, prio, kernel_cells=3, iterations=1)
    assert (out[6:14, 6:13:2][out[6:14, 6:13:2] != bev_id("sidewalk")] == bev_id("road")).all()  # gaps filled
    assert out[10, 6] == bev_id("sidewalk")  # observed cell kept
    assert out[0, 0] == IGNORE_ID and out[18, 18] == IGNORE_ID  # far from any label: still empty


def test_votes_ignore_points_outside_grid_height():
    pts = np.array([[0.0, 1.5, 10.0], [0.0, -20.0, 10.0], [0.0, 1.5, -1.0]], np.float32)
    ids = np.full(3, bev_id("road"), np.uint8)
    assert vote_counts(pts, ids, PAPER_GRID, BEV_STATIC).sum() == 1
