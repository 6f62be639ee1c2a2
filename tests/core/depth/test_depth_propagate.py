"""Geometric depth carried from an earlier frame by odometry (skyeye_core.depth.propagate): known pixels and depths."""

import numpy as np
import pytest
import torch

from skyeye_core.classes import FV_CLASSES
from skyeye_core.depth.propagate import carry_depth, propagated_depth
from skyeye_core.geometry.se3 import make_T

CAR, BUILDING = FV_CLASSES.index("car"), FV_CLASSES.index("building")
K = np.array([[100.0, 0, 50], [0, 100.0, 40], [0, 0, 1]])
H, W = 80, 100
FORWARD_5M = make_T(np.eye(3), np.array([0.0, 0.0, -5.0]))  # the camera drove 5 m along its optical axis


def _one_point(u, v, z_m, cls=CAR):
    d = np.zeros((H, W), np.float32)
    lab = np.full((H, W), 255, np.uint8)
    d[v, u], lab[v, u] = z_m, cls
    return d, lab


def test_a_point_10m_ahead_lands_at_5m_on_its_pixel_splatted_by_the_magnification():
    d, lab = _one_point(60, 40, 10.0)  # x = (60 - 50) * 10 / 100 = 1 m right
    out = carry_depth(d, lab, K, FORWARD_5M, np.full((H, W), CAR, np.uint8))
    # now 5 m ahead, 1 m right: u = 50 + 100 * 1 / 5 = 70; twice as near -> a 3x3 square (half-size 1)
    assert out[40, 70] == pytest.approx(5.0)
    assert np.count_nonzero(out) == 9 and np.all(out[39:42, 69:72] == pytest.approx(5.0))


def test_a_turn_and_a_drive_move_the_point_by_the_rotation_then_the_translation():
    yaw = np.deg2rad(10.0)  # about the optical y axis (down): x' = cos x + sin z, z' = -sin x + cos z
    R = np.array([[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0], [-np.sin(yaw), 0, np.cos(yaw)]])
    d, lab = _one_point(50, 40, 10.0)  # on the optical axis, 10 m ahead
    out = carry_depth(d, lab, K, make_T(R, np.array([0.0, 0.0, -5.0])), np.full((H, W), CAR, np.uint8))
    x, z = 10 * np.sin(yaw), 10 * np.cos(yaw) - 5.0  # (1.74, 4.85): u = 50 + 100 * x / z = 85.8 -> 86
    assert out[40, 86] == pytest.approx(z, rel=1e-6) and out[40, 14] == 0  # R.T would land it at u 14
    # another target camera (twice the size): the same point on the pixel of its own intrinsics
    K2 = np.array([[200.0, 0, 100], [0, 200.0, 80], [0, 0, 1]])
    out2 = carry_depth(d, lab, K, make_T(R, np.array([0.0, 0.0, -5.0])), np.full((2 * H, 2 * W), CAR, np.uint8), K2)
    assert out2[80, int(np.rint(100 + 200 * x / z))] == pytest.approx(z, rel=1e-6)


def test_a_point_keeps_no_depth_on_a_pixel_of_another_class_or_outside_the_classes():
    d, lab = _one_point(60, 40, 10.0)
    tgt = np.full((H, W), CAR, np.uint8)
    tgt[40, 70] = BUILDING
    out = carry_depth(d, lab, K, FORWARD_5M, tgt)
    assert out[40, 70] == 0 and out[40, 69] == pytest.approx(5.0)
    d, lab = _one_point(60, 40, 10.0, cls=FV_CLASSES.index("road"))  # flat classes are not carried
    assert not carry_depth(d, lab, K, FORWARD_5M, np.full((H, W), CAR, np.uint8)).any()


def test_the_nearest_point_wins_and_points_behind_the_camera_are_dropped():
    d = np.zeros((H, W), np.float32)
    lab = np.full((H, W), CAR, np.uint8)
    d[40, 50], d[40, 51] = 20.0, 4.0  # 4 m ahead: behind the camera after 5 m
    out = carry_depth(d, lab, K, FORWARD_5M, lab)
    assert out[40, 50] == pytest.approx(15.0) and out.max() == pytest.approx(15.0)
    near = np.zeros((H, W), np.float32)
    near[40, 52], near[40, 51] = 20.0, 10.0  # u 52.7 -> 53 at 15 m; u 52 at 5 m, its 3x3 square covers 53 too
    out = carry_depth(near, lab, K, FORWARD_5M, lab)
    assert out[40, 53] == pytest.approx(5.0) and out[40, 52] == pytest.approx(5.0)


def test_sources_agreeing_within_10_percent_give_their_median_and_a_lone_or_disagreeing_one_nothing():
    a, b, c = (np.zeros((2, 2), np.float32) for _ in range(3))
    a[0, 0], b[0, 0], c[0, 0] = 10.0, 10.5, 20.0  # 20 disagrees with the median 10.5
    a[0, 1] = 7.0  # one source only
    a[1, 0], b[1, 0] = 10.0, 14.0  # two that disagree
    out = propagated_depth([a, b, c], min_sources=2, agree_rel=0.1)
    assert out[0, 0] == pytest.approx(10.25)
    assert out[0, 1] == 0 and out[1, 0] == 0 and out[1, 1] == 0


def _car_world_extract(path):
    """Four frames driving at a box car 8 m ahead (x 0.5..2.5 m right, 1.4 m tall, front face fronto-parallel):
    the camera (1.5 m up, level) at 0, 3, 6, 6.5 m; from frame 2 on the car is cut by the image's bottom edge."""
    from skyeye_core.data import ArrayFrame, write_extract

    road = FV_CLASSES.index("road")
    R_base_cam = np.array([[0.0, 0, 1], [-1, 0, 0], [0, -1, 0]])
    T_base_cam = make_T(R_base_cam, np.array([0.0, 0.0, 1.5]))
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    rx, ry = (u - 50) / 100.0, (v - 40) / 100.0
    frames = []
    for k, x_m in enumerate((0.0, 3.0, 6.0, 6.5)):
        d = 8.0 - x_m
        lab = np.where(ry > 0, road, FV_CLASSES.index("sky")).astype(np.uint8)
        car = (rx * d >= 0.5) & (rx * d <= 2.5) & (ry * d >= 0.1) & (ry * d <= 1.5)
        lab[car] = CAR
        frames.append(ArrayFrame(stamp_ns=k * 100_000_000, T_odom_cam=make_T(R_base_cam, np.array([x_m, 0.0, 1.5])),
                                 rgb=np.zeros((H, W, 3), np.uint8), fv_labels=lab))
    return write_extract(path, K, T_base_cam, frames)


def test_training_samples_carry_the_cut_cars_depth_from_the_frames_that_saw_it_stand_on_the_road(tmp_path):
    from skyeye_core.depth.dataset import DepthSamples

    ex = _car_world_extract(tmp_path / "ex")
    kw = dict(image_wh=(W, H), offsets=(-1, 1), geometric="geometric")
    plain = DepthSamples.from_extracts([ex], **kw)
    carried = DepthSamples.from_extracts([ex], **kw, propagate=((-1, -2), 2, 0.1))
    assert [n.rsplit(":", 1)[1] for n in carried.names] == ["1", "2"]
    g_plain, g = plain.geo[1, 0].float().numpy(), carried.geo[1, 0].float().numpy()  # target frame 2: car 2 m ahead
    assert g_plain[60, 85] == 0  # cut by the bottom edge: no ground contact in view
    # seen standing on the road 8 m and 5 m ahead; the geometric source puts the contact on the row boundary below
    # the car's last row (v 58.5 and 70.5: 150 / 18.5 and 150 / 30.5 m), carried 6 m and 3 m: their median
    expected = np.median([150 / 18.5 - 6.0, 150 / 30.5 - 3.0])
    assert g[60, 85] == pytest.approx(expected, abs=2e-3) and abs(expected - 2.0) < 0.02
    road_px = (slice(75, 80), slice(0, 40))
    assert np.array_equal(g[road_px], g_plain[road_px])  # the frame's own geometric depth stays
    assert np.array_equal(carried.geo[0].numpy(), plain.geo[0].numpy())  # frame 1: one earlier frame, not enough


@pytest.mark.parametrize("loss, what", [({"ground_propagate_offsets": [2]}, "negative"),
                                        ({"ground_propagate_offsets": [-2, -2]}, "distinct"),
                                        ({"ground_propagate_offsets": [-2, -4], "ground_propagate_min_sources": 3},
                                         "min_sources")])
def test_the_profile_rejects_offsets_that_cannot_carry_anything(loss, what):
    from skyeye_core.depth.config import depth_config_from_dict, depth_config_to_dict, load_depth_profile

    d = depth_config_to_dict(load_depth_profile("lite"))
    d["loss"].update({"ground_propagate_offsets": [], **loss})
    with pytest.raises(Exception, match=what):
        depth_config_from_dict(d)
    assert load_depth_profile("lite").loss.ground_propagate_offsets == (-2, -4, -6, -8, -10)  # the lite default
    d["loss"].update({"ground_propagate_offsets": [-2, -4], "ground_propagate_min_sources": 2, "ground_weight": 0.0,
                      "ground_classes": "flat"})
    assert depth_config_from_dict(d).loss.ground_weight == 0.0  # the term off: nothing to carry, not an error


def test_two_loading_processes_give_the_serial_samples_in_the_order_of_the_extracts(tmp_path):
    from skyeye_core.data import ArrayFrame, Extract, write_extract
    from skyeye_core.depth.dataset import DepthSamples

    a = _car_world_extract(tmp_path / "a")
    car = Extract(a)  # a second extract of two scenes (4 + 5 frames): the tasks are scenes, the longest first
    frames = [ArrayFrame(stamp_ns=k * 100_000_000, T_odom_cam=car.frames[k % 4].T_odom_cam,
                         rgb=np.full((H, W, 3), 10 * k, np.uint8), fv_labels=car.fv_semantic(k % 4),
                         scene=int(k >= 4)) for k in range(9)]
    b = write_extract(tmp_path / "b", car.K_of(0), car.T_base_cam, frames)
    kw = dict(image_wh=(W, H), offsets=(-1, 1), labels=True, geometric="geometric", propagate=((-1, -2), 2, 0.1))
    serial = DepthSamples.from_extracts([a, b], **kw)
    parallel = DepthSamples.from_extracts([a, b], **kw, workers=2)
    root_b = Extract(b).root
    assert parallel.names == serial.names and len(serial) == 2 + 2 + 3
    assert [n for n in serial.names if n.startswith(f"{root_b}:")] == [f"{root_b}:{i}" for i in (1, 2, 5, 6, 7)]
    for key in ("images", "targets", "sources", "K", "T_src_tgt", "labels", "geo"):
        assert torch.equal(getattr(parallel, key), getattr(serial, key)), key
    # the second scene's samples index its own images: frame 5 of b (pixels 50) between frames 4 and 6
    k = serial.names.index(f"{root_b}:5")
    assert [int(serial.images[i].float().mean()) for i in [serial.targets[k], *serial.sources[k]]] == [50, 40, 60]
