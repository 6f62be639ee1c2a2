"""The stixels' overhang rule (GeometricDepthConfig.overhang_m): known answers on a level camera.

A bicycle seen side-on: its wheel touches the road, its frame floats above the road (the road is seen under it),
so the frame's own run "stands" on the road far behind the bicycle. With the rule, frame pixels within the class's
lateral reach of the wheel (measured at the wheel's depth) take the wheel's contact.
"""

from __future__ import annotations

import numpy as np
import pytest

from skyeye_core.classes import FV_CLASSES
from skyeye_core.depth.config import LossConfig
from skyeye_core.depth.geometric import GeometricDepthConfig, geometric_depth
from skyeye_core.geometry import make_K
from skyeye_core.sim import make_T_base_cam

ROAD, SKY, CAR, TW = (FV_CLASSES.index(n) for n in ("road", "sky", "car", "two_wheeler"))
W, H = 160, 64
FX = 100.0
K = make_K(FX, FX, 80.0, 24.0)
CAM_H = 1.55
T = make_T_base_cam(0.0, CAM_H, 1.2)
WHEEL_D = CAM_H / ((39.5 - 24.0) / FX)  # 10.0 m: contact ray through the wheel/road boundary v = 39.5
FRAME_D = CAM_H / ((30.5 - 24.0) / FX)  # 23.85 m: the frame's run ends on the road at v = 30.5


def _bike() -> np.ndarray:
    lab = np.full((H, W), SKY, np.uint8)
    lab[24:] = ROAD
    lab[25:40, 60:62] = TW  # the wheel: down to the road
    lab[25:31, 62:70] = TW  # the frame: 1 .. 8 columns right of the wheel, road seen below it
    return lab


def test_without_the_rule_the_floating_frame_gets_the_far_road_contact():
    d = geometric_depth(_bike(), K, T, GeometricDepthConfig(raised_height_m=0.0))
    assert np.allclose(d[25:40, 60:62], WHEEL_D, rtol=1e-5)
    assert np.allclose(d[25:31, 62:70], FRAME_D, rtol=1e-5)


def test_frame_within_reach_takes_the_wheel_contact_and_beyond_reach_keeps_its_own():
    cfg = GeometricDepthConfig(raised_height_m=0.0, overhang_m={"two_wheeler": 0.6})
    d = geometric_depth(_bike(), K, T, cfg)
    # column 61 + s lies s * 10 m / 100 px = 0.1 s m beside the wheel's last column: s <= 6 is within 0.6 m
    assert np.allclose(d[25:31, 62:68], WHEEL_D, rtol=1e-5)
    assert np.allclose(d[25:31, 68:70], FRAME_D, rtol=1e-5)
    assert np.allclose(d[25:40, 60:62], WHEEL_D, rtol=1e-5)  # the wheel keeps its own
    assert (d[40:, 60:70] > 0).all() and np.allclose(d[40:, 60:70], geometric_depth(_bike(), K, T)[40:, 60:70])


def test_ratio_threshold_keeps_contacts_that_are_not_far_enough_behind():
    # the frame is 23.85 / 10 = 2.385 times farther: a threshold of 2.5 leaves it, 2.3 swaps it
    keep = geometric_depth(_bike(), K, T, GeometricDepthConfig(raised_height_m=0.0, overhang_m={"two_wheeler": 0.6},
                                                              overhang_min_ratio=2.5))
    swap = geometric_depth(_bike(), K, T, GeometricDepthConfig(raised_height_m=0.0, overhang_m={"two_wheeler": 0.6},
                                                              overhang_min_ratio=2.3))
    assert np.allclose(keep[25:31, 62:68], FRAME_D, rtol=1e-5)
    assert np.allclose(swap[25:31, 62:68], WHEEL_D, rtol=1e-5)


def test_rule_stays_within_one_connected_object_and_its_classes():
    lab = _bike()
    lab[25:31, 56:58] = TW  # a second bicycle's frame 3-4 columns left of the wheel, road between: not connected
    lab[25:31, 70:74] = CAR  # a car's floating part touching the frame: another class
    cfg = GeometricDepthConfig(raised_height_m=0.0, overhang_m={"two_wheeler": 0.6})
    d = geometric_depth(lab, K, T, cfg)
    assert np.allclose(d[25:31, 56:58], FRAME_D, rtol=1e-5)
    assert np.allclose(d[25:31, 70:74], FRAME_D, rtol=1e-5)
    assert np.allclose(d[25:31, 62:68], WHEEL_D, rtol=1e-5)
    # the rule for cars does not apply (only the classes named): the same frame labelled car keeps its own too
    lab2 = _bike()
    lab2[lab2 == TW] = CAR
    d2 = geometric_depth(lab2, K, T, cfg)
    assert np.allclose(d2[25:31, 62:70], FRAME_D, rtol=1e-5)


def test_config_normalises_the_mapping_and_rejects_bad_entries():
    cfg = GeometricDepthConfig(overhang_m={"truck": 0.3, "person": 1})
    assert cfg.overhang_m == (("person", 1.0), ("truck", 0.3))
    assert GeometricDepthConfig(overhang_m=[["truck", 0.3], ["person", 1.0]]) == cfg  # the JSON / YAML round trip
    with pytest.raises(ValueError, match="building"):
        GeometricDepthConfig(overhang_m={"building": 0.3})
    with pytest.raises(ValueError, match="reach > 0"):
        GeometricDepthConfig(overhang_m={"person": -0.3})
    with pytest.raises(ValueError, match="overhang_min_ratio"):
        GeometricDepthConfig(overhang_m={"person": 0.3}, overhang_min_ratio=0.9)
    assert LossConfig(ground_overhang_m={"two_wheeler": 0.6}).ground_overhang_m == (("two_wheeler", 0.6),)
    with pytest.raises(ValueError, match="loss.ground_overhang_m"):
        LossConfig(ground_overhang_m={"sky": 0.6})


def test_depth_training_targets_apply_the_rule(tmp_path):
    """``DepthSamples.from_extracts(overhang_m=...)`` (``loss.ground_overhang_m``) gives the floating frame the
    wheel's contact in the geometric target; without it the frame keeps the far road contact."""
    from skyeye_core.data import ArrayFrame, write_extract
    from skyeye_core.depth.dataset import DepthSamples
    from skyeye_core.geometry.se3 import make_T

    R_base_cam = np.array([[0.0, 0, 1], [-1, 0, 0], [0, -1, 0]])  # level camera, CAM_H up
    lab = _bike()
    frames = [ArrayFrame(stamp_ns=k * 100_000_000, T_odom_cam=make_T(R_base_cam, np.array([0.01 * k, 0.0, CAM_H])),
                         rgb=np.zeros((H, W, 3), np.uint8), fv_labels=lab) for k in range(3)]
    ex = write_extract(tmp_path / "ex", K, make_T(R_base_cam, np.array([0.0, 0.0, CAM_H])), frames)
    kw = dict(image_wh=(W, H), offsets=(-1, 1), geometric="geometric")
    plain = DepthSamples.from_extracts([ex], **kw).geo[0, 0].float().numpy()
    rule = DepthSamples.from_extracts([ex], **kw, overhang_m=(("two_wheeler", 0.6),)).geo[0, 0].float().numpy()
    assert np.allclose(plain[25:31, 62:70], FRAME_D, rtol=2e-3)  # float16 targets
    assert np.allclose(rule[25:31, 62:68], WHEEL_D, rtol=2e-3)
    assert np.allclose(rule[25:31, 68:70], FRAME_D, rtol=2e-3)
