"""Tree crowns in the depth training targets: above the canopy height no stixel target, the contact as a bound."""

import numpy as np
import pytest

from skyeye_core.classes import FV_CLASSES
from skyeye_core.geometry.se3 import make_T

ROAD, SKY, VEG, CAR = (FV_CLASSES.index(n) for n in ("road", "sky", "vegetation", "car"))
H, W = 80, 100
K = np.array([[100.0, 0, 50], [0, 100.0, 40], [0, 0, 1]])
CAM_H = 1.5


def _tree_extract(path):
    """Three frames of one static view (level camera 1.5 m up): road from row 50, a tree (trunk + crown, one
    vegetation run, columns 20-29) and a car (columns 60-69) on rows 10-49, both standing on row 50."""
    from skyeye_core.data import ArrayFrame, write_extract

    R_base_cam = np.array([[0.0, 0, 1], [-1, 0, 0], [0, -1, 0]])
    T_base_cam = make_T(R_base_cam, np.array([0.0, 0.0, CAM_H]))
    lab = np.full((H, W), SKY, np.uint8)
    lab[50:] = ROAD
    lab[10:50, 20:30] = VEG
    lab[10:50, 60:70] = CAR
    frames = [ArrayFrame(stamp_ns=k * 100_000_000, T_odom_cam=make_T(R_base_cam, np.array([0.01 * k, 0.0, CAM_H])),
                         rgb=np.zeros((H, W, 3), np.uint8), fv_labels=lab) for k in range(3)]
    return write_extract(path, K, T_base_cam, frames)


@pytest.mark.parametrize("edge", [True, False])
def test_crown_pixels_above_2m_lose_the_stixel_target_and_keep_it_as_an_upper_bound(tmp_path, edge):
    from skyeye_core.depth.dataset import DepthSamples

    ex = _tree_extract(tmp_path / "ex")
    kw = dict(image_wh=(W, H), offsets=(-1, 1), geometric="geometric",
              edge_classes=(CAR,) if edge else None)
    plain = DepthSamples.from_extracts([ex], **kw)
    capped = DepthSamples.from_extracts([ex], **kw, canopy_height_m=2.0)
    contact = CAM_H / ((49.5 - 40.0) / 100.0)  # the ray through the run/road boundary v = 49.5: 15.79 m
    g_plain, g = plain.geo[0, 0].float().numpy(), capped.geo[0, 0].float().numpy()
    # at z = 15.79 m a pixel centre is 1.5 - (v - 40) / 100 * 15.79 m high: 2 m at v = 36.8, so rows 37-49 stay
    assert np.allclose(g_plain[10:50, 20:30], contact, rtol=1e-3)
    assert np.allclose(g[37:50, 20:30], contact, rtol=1e-3) and (g[10:37, 20:30] == 0).all()
    assert np.allclose(g[10:50, 60:70], contact, rtol=1e-3)  # the car keeps its whole run
    if edge:
        e = capped.edge[0, 0].float().numpy()
        assert np.allclose(e[10:37, 20:30], contact, rtol=1e-3)  # the crown: nearer than its trunk's plane
        assert (e[37:, 20:30] == 0).all() and (e[:, 60:70] == 0).all()  # a target, not a bound; the car: on view
        assert not plain.edge.any()  # without the cap nothing is bounded (no run touches the bottom edge)
    else:
        assert capped.edge is None


def test_car_pixels_above_the_roof_height_lose_the_stixel_target_and_keep_it_as_a_band(tmp_path):
    from skyeye_core.depth.dataset import DepthSamples

    ex = _tree_extract(tmp_path / "ex")
    kw = dict(image_wh=(W, H), offsets=(-1, 1), geometric="geometric", edge_classes=(CAR,))
    s = DepthSamples.from_extracts([ex], **kw, roof_height_m=0.8)
    contact = CAM_H / ((49.5 - 40.0) / 100.0)  # 15.79 m
    # at z = 15.79 m a pixel centre is 1.5 - (v - 40) / 100 * 15.79 m high: 0.8 m at v = 44.4, so rows 45-49 stay
    g, e = s.geo[0, 0].float().numpy(), s.edge[0, 0].float().numpy()
    assert np.allclose(g[45:50, 60:70], contact, rtol=1e-3) and (g[10:45, 60:70] == 0).all()
    assert np.allclose(e[10:45, 60:70], -contact, rtol=1e-3)  # negative: the lower end of a band
    assert (e[45:, 60:70] == 0).all()
    assert np.allclose(g[10:50, 20:30], contact, rtol=1e-3) and (e[:, 20:30] == 0).all()  # vegetation: no roof cap


def test_roof_pixels_take_no_carried_depth_while_the_face_keeps_its_target(tmp_path):
    from skyeye_core.depth.dataset import DepthSamples

    ex = _tree_extract(tmp_path / "ex")
    kw = dict(image_wh=(W, H), offsets=(-1, 1), geometric="geometric", edge_classes=(CAR,),
              propagate=((-1,), 1, 0.1))
    plain = DepthSamples.from_extracts([ex], **kw)  # target frame 1, frame 0 carried into it
    s = DepthSamples.from_extracts([ex], **kw, roof_height_m=0.8)
    contact = CAM_H / ((49.5 - 40.0) / 100.0)
    g, e = s.geo[0, 0].float().numpy(), s.edge[0, 0].float().numpy()
    assert np.allclose(plain.geo[0, 0].float().numpy()[10:50, 60:70], contact, rtol=2e-3)
    assert (g[10:45, 60:70] == 0).all()  # frame 0's stixels of the roof (on the face) are not carried in
    assert np.allclose(e[10:45, 60:70], -contact, rtol=2e-3) and np.allclose(g[45:50, 60:70], contact, rtol=2e-3)


def test_a_car_cut_by_the_bottom_edge_keeps_its_carried_depth_roof_included(tmp_path):
    from skyeye_core.data import ArrayFrame, write_extract
    from skyeye_core.depth.dataset import DepthSamples

    R_base_cam = np.array([[0.0, 0, 1], [-1, 0, 0], [0, -1, 0]])
    seen = np.full((H, W), SKY, np.uint8)
    seen[50:] = ROAD
    seen[10:50, 60:70] = CAR  # frame 0: standing on row 50
    cut = seen.copy()
    cut[10:, 60:70] = CAR  # frames 1-2: the same car now reaches the image's bottom edge (no contact)
    frames = [ArrayFrame(stamp_ns=k * 100_000_000, T_odom_cam=make_T(R_base_cam, np.array([0.01 * k, 0.0, CAM_H])),
                         rgb=np.zeros((H, W, 3), np.uint8), fv_labels=seen if k == 0 else cut) for k in range(3)]
    ex = write_extract(tmp_path / "ex", K, make_T(R_base_cam, np.array([0.0, 0.0, CAM_H])), frames)
    s = DepthSamples.from_extracts([ex], image_wh=(W, H), offsets=(-1, 1), geometric="geometric",
                                   edge_classes=(CAR,), propagate=((-1,), 1, 0.1), roof_height_m=0.8)
    g = s.geo[0, 0].float().numpy()
    contact = CAM_H / ((49.5 - 40.0) / 100.0)
    assert np.allclose(g[10:50, 60:70], contact, rtol=0.01)  # carried from frame 0, the rows above 0.8 m too
    assert (s.edge[0, 0].float().numpy()[10:50, 60:70] >= 0).all()  # no band: the target has no stixel of its own
