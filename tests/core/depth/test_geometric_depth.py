"""Geometric depth (ground plane + stixels) and the fused rule: known answers from camera height and pitch."""

from __future__ import annotations

import math

import numpy as np
import pytest

from skyeye_core.classes import FV_CLASSES
from skyeye_core.depth.fused import FusedDepthConfig, fuse_depth
from skyeye_core.depth.geometric import GeometricDepthConfig, geometric_depth, run_bottom_rows
from skyeye_core.errors import InputError
from skyeye_core.geometry import make_K
from skyeye_core.sim import make_T_base_cam

ROAD, SIDEWALK, SKY, CAR, BUILDING = (FV_CLASSES.index(n) for n in ("road", "sidewalk", "sky", "car", "building"))
W, H = 160, 64
K = make_K(100.0, 100.0, 80.0, 24.0)
CAM_H = 1.55


def _scene(horizon_row: int) -> np.ndarray:
    lab = np.full((H, W), SKY, np.uint8)
    lab[horizon_row:] = ROAD
    return lab


@pytest.mark.parametrize("pitch_deg", [0.0, 5.0])
def test_road_gets_the_exact_plane_depth(pitch_deg):
    T = make_T_base_cam(pitch_deg, CAM_H, 1.2)
    lab = _scene(30)
    d = geometric_depth(lab, K, T, GeometricDepthConfig(raised_height_m=0.0))
    th = math.radians(pitch_deg)
    for v, u in [(30, 80), (45, 10), (63, 150)]:
        y = (v - 24.0) / 100.0  # the ground depth does not depend on the column for a roll-free camera
        # a point d * (x, y, 1) drops d * (y cos th + sin th) below the camera: the ground when that equals CAM_H
        expected = CAM_H / (y * math.cos(th) + math.sin(th))
        assert d[v, u] == pytest.approx(expected, rel=1e-5)
    assert (d[:30] == 0).all()  # sky: no depth


def test_sidewalk_sits_on_the_curb_height():
    T = make_T_base_cam(0.0, CAM_H, 1.2)
    lab = _scene(30)
    lab[:, :40] = np.where(lab[:, :40] == ROAD, SIDEWALK, lab[:, :40])
    d = geometric_depth(lab, K, T, GeometricDepthConfig(raised_height_m=0.15))
    y = (50 - 24.0) / 100.0
    assert d[50, 10] == pytest.approx((CAM_H - 0.15) / y, rel=1e-5)
    assert d[50, 100] == pytest.approx(CAM_H / y, rel=1e-5)


def test_box_on_the_road_gets_its_ground_contact_depth_and_a_facade_on_it_none():
    T = make_T_base_cam(0.0, CAM_H, 1.2)
    lab = _scene(30)
    lab[20:40, 60:90] = CAR  # the car stands on the road at row 40 (its lowest row is 39)
    lab[5:20, 60:70] = BUILDING  # a facade seen above the car: it stands on the car, not on the ground
    d = geometric_depth(lab, K, T)
    contact = CAM_H / ((39.5 - 24.0) / 100.0)  # the ray through the car/road boundary v = 39.5
    assert np.allclose(d[20:40, 60:90], contact, rtol=1e-5)
    assert (d[5:20, 60:70] == 0).all()
    assert d[40, 70] == pytest.approx(CAM_H / 0.16, rel=1e-5)  # the road right under it


def test_box_contact_through_a_thin_unlabelled_gap_and_not_through_a_wide_one():
    T = make_T_base_cam(0.0, CAM_H, 1.2)
    lab = _scene(30)
    lab[20:38, 60:70] = CAR
    lab[38:40, 60:70] = 255  # 2 unlabelled rows between car and road
    lab[20:35, 100:110] = CAR
    lab[35:40, 100:110] = 255  # 5 rows
    d = geometric_depth(lab, K, T, GeometricDepthConfig(contact_gap_px=2))
    assert np.allclose(d[20:38, 60:70], CAM_H / 0.155, rtol=1e-5)
    assert (d[20:35, 100:110] == 0).all() and (d[35:40, 100:110] == 0).all()


def test_pitched_camera_box_depth_is_the_vertical_plane_through_the_contact():
    pitch = 4.0
    T = make_T_base_cam(pitch, CAM_H, 1.2)
    lab = _scene(20)
    lab[10:40, 60:90] = CAR
    d = geometric_depth(lab, K, T)
    th = math.radians(pitch)
    y = (39.5 - 24.0) / 100.0
    dc = CAM_H / (y * math.cos(th) + math.sin(th))
    # contact point (camera) and its horizontal distance: every car pixel of that column lies at that distance
    P = np.array([0.0, y * dc, dc])
    fwd_dist = P[2] * math.cos(th) - P[1] * math.sin(th)
    for v in (10, 25, 39):
        yv = (v - 24.0) / 100.0
        dv = d[v, 80]
        assert dv * math.cos(th) - yv * dv * math.sin(th) == pytest.approx(fwd_dist, rel=1e-5)


def test_horizon_below_the_image_is_a_clear_error_and_above_it_works():
    lab = _scene(0)
    with pytest.raises(InputError, match="horizon below the image"):
        geometric_depth(lab, K, make_T_base_cam(-40.0, CAM_H, 1.2))  # looking up: nothing is ground
    d = geometric_depth(lab, K, make_T_base_cam(40.0, CAM_H, 1.2))  # looking down: all ground
    assert (d > 0).all()


def test_missing_or_implausible_extrinsics_name_what_is_needed():
    lab = _scene(30)
    with pytest.raises(InputError, match="tf_static"):
        geometric_depth(lab, K, None)
    with pytest.raises(InputError, match="T-base-cam"):
        geometric_depth(lab, K, np.eye(4))  # camera on the ground


def test_fused_picks_the_geometry_where_the_network_is_perturbed():
    T = make_T_base_cam(0.0, CAM_H, 1.2)
    lab = _scene(30)
    lab[20:40, 60:90] = CAR
    lab[5:20, 60:70] = BUILDING
    geo = geometric_depth(lab, K, T)
    net = geo * 1.03  # agrees within the tolerance everywhere ...
    net[:5] = 50.0  # sky
    net[5:20, 60:70] = 30.0  # geometry has nothing here
    net[45:50, :] *= 1.6  # ... but here: perturbed by 60 %
    cfg = FusedDepthConfig(agree_rel=0.15, flat_geometry=False, fill_vertical=True)
    f = fuse_depth(geo, net, lab, cfg)  # fill_vertical on below
    assert np.allclose(f[45:50], geo[45:50])  # disagreement: geometry
    assert np.allclose(f[50:], net[50:])  # agreement: the network
    assert np.allclose(f[20:40, 60:90], net[20:40, 60:90])  # the car agrees too
    f0 = fuse_depth(geo, net, lab, FusedDepthConfig(agree_rel=0.15, fill_vertical=True))  # flat classes keep the plane
    assert np.allclose(f0[50:], geo[50:]) and np.allclose(f0[20:40, 60:90], net[20:40, 60:90])
    assert np.allclose(f[5:20, 60:70], 30.0)  # no geometry: the network (a vertical class)
    assert (f[:5] == 0).all()  # sky: none
    f2 = fuse_depth(geo, net, lab, FusedDepthConfig(agree_rel=0.15, fill_vertical=False, flat_geometry=False))
    assert (f2[5:20, 60:70] == 0).all()


def test_fused_fill_classes_fill_only_the_named_vertical_classes():
    T = make_T_base_cam(0.0, CAM_H, 1.2)
    lab = _scene(30)
    lab[5:20, 60:70] = BUILDING  # standing on the car below: no geometry
    lab[20:40, 60:90] = CAR
    lab[H - 2:, 0:10] = CAR  # a car on the image's bottom edge: no geometry either
    geo = geometric_depth(lab, K, T)
    assert (geo[5:20, 60:70] == 0).all() and (geo[H - 2:, 0:10] == 0).all()
    net = np.full(geo.shape, 7.0, np.float32)
    f = fuse_depth(geo, net, lab, FusedDepthConfig(agree_rel=0.0, fill_vertical=True, fill_classes=("car", "truck")))
    assert np.allclose(f[H - 2:, 0:10], 7.0)  # the cut car: the network
    assert (f[5:20, 60:70] == 0).all()  # the facade is not a fill class: none
    assert np.allclose(f[20:40, 60:90], geo[20:40, 60:90])  # agree_rel 0: the geometry wherever it has depth
    with pytest.raises(ValueError, match="fill_classes.*'road'"):
        FusedDepthConfig(fill_classes=("road",))


def test_run_bottom_rows_are_the_lowest_row_of_each_same_class_run():
    lab = np.array([[SKY, SKY], [CAR, CAR], [CAR, ROAD], [ROAD, CAR]], np.uint8)
    assert run_bottom_rows(lab).tolist() == [[0, 0], [2, 1], [2, 2], [3, 3]]  # (row, col); the bottom row ends runs


def test_fused_shape_rule_scales_the_stixel_by_the_networks_ratio_to_the_contact_pixel():
    T = make_T_base_cam(0.0, CAM_H, 1.2)
    lab = _scene(30)
    lab[20:40, 60:90] = CAR  # stands on the road at row 40: stixel depth of that contact on every pixel
    lab[10:20, 60:90] = BUILDING  # on the car: no geometry, untouched
    geo = geometric_depth(lab, K, T)
    contact = geo[39, 70]
    assert contact > 0 and np.allclose(geo[20:40, 60:90], contact)
    # the network's own scale is wrong and differs per column; its road below the car reads 2x (a wrong pixel to
    # take as the contact)
    col_scale = 9.0 + 0.1 * np.arange(W, dtype=np.float32)[None, :]
    net = np.repeat(col_scale, H, axis=0)
    net[40:] *= 2.0
    net[20:25] *= 1.2  # the roof: 20 % farther than the contact
    net[25:30] *= 3.0  # an outlier: clipped to shape_max_ratio
    net[30:35] *= 0.8  # nearer than the contact: clipped to the contact (nothing stands in front of it)
    cfg = FusedDepthConfig(agree_rel=0.0, shape_classes=("car",), shape_max_ratio=1.5, geometry_check_log=None)
    f = fuse_depth(geo, net, lab, cfg)
    assert np.allclose(f[20:25, 60:90], contact * 1.2, rtol=1e-5)
    assert np.allclose(f[25:30, 60:90], contact * 1.5, rtol=1e-5)
    assert np.allclose(f[30:40, 60:90], contact, rtol=1e-5)  # the clipped-near band and the contact rows themselves
    assert (f[10:20, 60:90] == 0).all() and np.array_equal(f[lab == ROAD], geo[lab == ROAD])
    assert np.array_equal(fuse_depth(geo, net, lab, FusedDepthConfig(agree_rel=0.0, geometry_check_log=None)), geo)
    # rule 2b takes precedence over rule 1: a network that agrees with the stixel still only lends its ratio
    agreeing = np.where(lab == CAR, np.float32(contact) * np.where(np.arange(H)[:, None] < 25, 1.1, 1.0), geo)
    f1 = fuse_depth(geo, agreeing.astype(np.float32), lab, FusedDepthConfig(agree_rel=0.15, shape_classes=("car",),
                                                                           geometry_check_log=None))
    assert np.allclose(f1[20:25, 60:90], contact * 1.1, rtol=1e-5) and np.allclose(f1[25:40, 60:90], contact)
    with pytest.raises(ValueError, match="shape_classes.*'sky'"):
        FusedDepthConfig(shape_classes=("sky",))
    with pytest.raises(ValueError, match="shape_max_ratio"):
        FusedDepthConfig(shape_max_ratio=0.9)


def test_a_tree_crown_above_the_canopy_height_gets_no_stixel_depth_its_trunk_and_a_car_keep_theirs():
    VEG = FV_CLASSES.index("vegetation")
    T = make_T_base_cam(0.0, CAM_H, 1.2)
    lab = _scene(30)
    lab[0:40, 20:30] = VEG  # a trunk + crown standing on the road at row 40: contact at 1.55 / 0.155 = 10 m
    lab[0:40, 60:70] = CAR  # a (very tall) car standing on the same row
    contact = CAM_H / ((39.5 - 24.0) / 100.0)
    capped = geometric_depth(lab, K, T, GeometricDepthConfig(canopy_height_m=2.0))
    plain = geometric_depth(lab, K, T)
    # a pixel centre on the plane z = 10 m is 1.55 - (v - 24) / 100 * 10 m above the road: 2 m at v = 19.5,
    # so rows 20-39 (<= 1.95 m) keep the contact's depth and rows 0-19 (>= 2.05 m) lose it
    assert np.allclose(capped[20:40, 20:30], contact, rtol=1e-5) and (capped[:20, 20:30] == 0).all()
    assert np.allclose(plain[0:40, 20:30], contact, rtol=1e-5)
    assert np.allclose(capped[0:40, 60:70], contact, rtol=1e-5)  # only vegetation overhangs
    with pytest.raises(ValueError, match="canopy_height_m"):
        GeometricDepthConfig(canopy_height_m=0.0)


def test_car_pixels_above_the_roof_height_get_no_stixel_depth_a_building_keeps_its_run():
    T = make_T_base_cam(0.0, CAM_H, 1.2)
    lab = _scene(30)
    lab[20:40, 60:90] = CAR  # standing on the road at row 40: contact at 1.55 / 0.155 = 10 m
    lab[0:40, 20:30] = BUILDING
    contact = CAM_H / ((39.5 - 24.0) / 100.0)
    capped = geometric_depth(lab, K, T, GeometricDepthConfig(roof_height_m=0.8))
    # on the plane z = 10 m a pixel centre is 1.55 - (v - 24) / 100 * 10 m high: 0.8 m at v = 31.5, so rows 32-39
    # (<= 0.75 m) keep the contact's depth and rows 20-31 (>= 0.85 m) lose it
    assert np.allclose(capped[32:40, 60:90], contact, rtol=1e-5) and (capped[20:32, 60:90] == 0).all()
    assert np.allclose(capped[0:40, 20:30], contact, rtol=1e-5)
    with pytest.raises(ValueError, match="roof_height_m"):
        GeometricDepthConfig(roof_height_m=-1.0)


def test_fused_rejects_a_frame_whose_road_disagrees_with_the_ground_plane_and_keeps_one_that_agrees():
    from skyeye_core.depth.fused import ground_disagreement

    T = make_T_base_cam(0.0, CAM_H, 1.2)
    lab = _scene(30)
    lab[20:40, 60:90] = CAR
    geo = geometric_depth(lab, K, T)
    road = (lab == ROAD) & (geo > 3) & (geo < 40)
    assert road.sum() >= 500  # rows 30-63 of 160 columns, minus the car
    # as from a pitch error of 1-2 degrees: the extrinsics' plane puts every road point nearer than the image shows
    wrong = geo * np.float32(1.2)
    assert ground_disagreement(geo, wrong, lab) == pytest.approx(math.log(1.2), rel=1e-5)
    assert np.array_equal(fuse_depth(geo, wrong, lab), wrong)  # the network's depth on every pixel
    near_right = geo * np.float32(1.01)  # within the network's noise on a correct plane: the rule as before
    f = fuse_depth(geo, near_right, lab)
    assert np.array_equal(f[road], geo[road])  # flat classes keep the plane
    assert np.allclose(f[20:40, 60:90], near_right[20:40, 60:90])  # the car agrees within 15 %: the network
    # too few road pixels to judge (a frame filled by a truck), or the check off: the rule as before
    assert ground_disagreement(geo, wrong, lab, min_px=int(road.sum()) + 1) is None
    off = fuse_depth(geo, wrong, lab, FusedDepthConfig(geometry_check_log=None))
    assert np.array_equal(off[road], geo[road])
    with pytest.raises(ValueError, match="geometry_check_log"):
        FusedDepthConfig(geometry_check_log=0.0)
