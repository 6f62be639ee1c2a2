"""DBSCAN instances, RANSAC ellipse and oriented boxes: known-answer tests."""

import numpy as np
import pytest

from skyeye_core.classes import IGNORE_ID, bev_id
from skyeye_core.geometry import PAPER_GRID
from skyeye_core.pseudolabels.boxes import Box, box_corners, box_from_cluster, rasterise_boxes
from skyeye_core.pseudolabels.ellipse import (
    conic_to_ellipse,
    ellipse_to_conic,
    fit_ellipse_direct,
    fit_ellipse_ransac,
    sampson_distance,
)
from skyeye_core.pseudolabels.instances import cluster_points


def ellipse_points(n, cx, cy, a, b, th, rng, noise=0.01):
    t = rng.uniform(0, 2 * np.pi, n)
    x, y = a * np.cos(t), b * np.sin(t)
    p = np.c_[cx + x * np.cos(th) - y * np.sin(th), cy + x * np.sin(th) + y * np.cos(th)]
    return p + rng.normal(0, noise, p.shape)


def test_dbscan_two_separated_blobs_give_two_clusters_and_noise_is_dropped():
    rng = np.random.default_rng(0)
    a = rng.normal([0, 1, 10], 0.3, (400, 3))
    b = rng.normal([5, 1, 12], 0.3, (250, 3))
    stray = np.array([[20.0, 1.0, 30.0], [-10.0, 0.0, 5.0]])
    pts = np.r_[a, b, stray]
    cl = cluster_points(pts, eps_m=0.5, min_samples=10, min_cluster_points=20, voxel_m=0.1)
    assert len(cl) == 2
    centres = sorted(tuple(np.round(pts[c].mean(axis=0))) for c in cl)
    assert centres == [(0.0, 1.0, 10.0), (5.0, 1.0, 12.0)]
    members = np.concatenate(cl)
    assert 650 - 20 < len(members) <= 650 and 650 not in members and 651 not in members  # strays are noise


def test_small_cluster_is_dropped():
    rng = np.random.default_rng(1)
    big = rng.normal([0, 1, 10], 0.3, (400, 3))
    tiny = rng.normal([6, 1, 10], 0.05, (30, 3))  # ~a few voxels after 0.1 m downsampling
    pts = np.r_[big, tiny]
    cl = cluster_points(pts, eps_m=0.5, min_samples=3, min_cluster_points=20, voxel_m=0.1)
    assert len(cl) == 1 and abs(pts[cl[0], 0].mean()) < 0.5


def test_conic_round_trip():
    e = conic_to_ellipse(ellipse_to_conic(1.0, -2.0, 3.0, 1.0, 0.4))
    assert e == pytest.approx((1.0, -2.0, 3.0, 1.0, 0.4))
    assert conic_to_ellipse(np.array([1.0, 0, -1.0, 0, 0, -1.0])) is None  # a hyperbola


def test_ransac_recovers_known_ellipse_with_20_percent_outliers():
    rng = np.random.default_rng(42)
    inl = ellipse_points(160, 3.0, 12.0, 2.2, 0.9, 0.5, rng)
    out = rng.uniform([0.0, 9.0], [6.0, 15.0], (40, 2))  # 20 % outliers
    e = fit_ellipse_ransac(np.r_[inl, out], iterations=200, inlier_m=0.1, rng=7)
    assert e is not None
    assert (e.cx, e.cy) == pytest.approx((3.0, 12.0), abs=0.05)
    assert (e.a, e.b) == pytest.approx((2.2, 0.9), abs=0.05)
    assert e.theta == pytest.approx(0.5, abs=0.03)
    assert e.num_inliers >= 155
    # the plain direct fit is pulled off by the outliers
    plain = conic_to_ellipse(fit_ellipse_direct(np.r_[inl, out]))
    assert plain is None or abs(plain[2] - 2.2) + abs(plain[3] - 0.9) > 0.1


def test_sampson_distance_of_points_near_a_circle():
    c = ellipse_to_conic(0.0, 0.0, 1.0, 1.0, 0.0)
    d = sampson_distance(c, np.array([[1.0, 0.0], [1.1, 0.0], [0.0, -0.95]]))
    assert d == pytest.approx([0.0, 0.1, 0.05], abs=0.006)


def test_box_from_side_view_grows_away_from_camera_and_keeps_heading():
    # the visible left side of a car 4.4 m long heading along +z, at x = 3 m: a line of points
    rng = np.random.default_rng(3)
    side = np.c_[np.full(80, 3.0) + rng.normal(0, 0.02, 80), np.linspace(10.0, 14.4, 80)]
    e = fit_ellipse_ransac(side, inlier_m=0.15, max_semi_axis=5.5, rng=0)
    box = box_from_cluster(side, e, bev_id("car"), (3.5, 5.5), (1.5, 2.2))
    assert abs(np.cos(box.heading_rad)) < 0.1  # length axis along z
    assert box.length_m == pytest.approx(4.4, abs=0.25)
    assert box.width_m == pytest.approx(1.5)  # clamped up to the prior minimum ...
    assert box.cx_m == pytest.approx(3.0 + 0.75, abs=0.1)  # ... on the far side from the camera


def test_box_of_a_rear_view_turns_the_short_axis_into_the_width():
    rear = np.c_[np.linspace(-0.9, 0.9, 60), np.full(60, 20.0)]  # car ahead, only its 1.8 m rear seen
    box = box_from_cluster(rear, None, bev_id("car"), (3.5, 5.5), (1.5, 2.2))
    assert box.width_m == pytest.approx(1.8, abs=0.1) and box.length_m == pytest.approx(3.5)
    assert abs(np.sin(box.heading_rad)) > 0.99  # heading along z
    assert box.cz_m > 20.0  # grown away from the camera


def test_rasterised_box_covers_expected_cells():
    cell = PAPER_GRID.bev_cell_m
    grid_x = lambda col: PAPER_GRID.x_min_m + (col + 0.5) * cell  # noqa: E731
    b = Box(grid_x(400), (100 + 0.5) * cell, 21 * cell, 11 * cell, 0.0, bev_id("car"))
    out = np.full(PAPER_GRID.bev_shape_zx, IGNORE_ID, np.uint8)
    rasterise_boxes([b], PAPER_GRID, out)
    rows, cols = np.nonzero(out == bev_id("car"))
    assert (rows.min(), rows.max(), cols.min(), cols.max()) == (95, 105, 390, 410)
    assert len(rows) == 11 * 21
    assert box_corners(b).shape == (4, 2)
