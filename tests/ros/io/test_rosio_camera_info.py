"""sensor_msgs/CameraInfo -> intrinsics (P for rectified, K for raw; binning and ROI)."""

import numpy as np
import pytest

from skyeye_core.errors import InputError
from skyeye_core.geometry import make_K, project
from skyeye_ros import convert as C
from skyeye_ros.bag import messages as M
from skyeye_ros.bag import typestore


def _info(width=1280, height=960, K=(800.0, 820.0, 640.0, 480.0), P=(700.0, 710.0, 630.0, 470.0),
          binning=(0, 0), roi=(0, 0, 0, 0)):
    msg = M.camera_info_msg(make_K(*K), width, height, 5, "camera_optical_frame")
    p = np.zeros((3, 4))
    p[:, :3] = make_K(*P)
    msg.p = p.reshape(12)
    msg.binning_x, msg.binning_y = binning
    msg.roi.x_offset, msg.roi.y_offset, msg.roi.width, msg.roi.height = roi
    return msg


def test_plain_info_gives_P_for_rectified_and_K_for_raw():
    K_rect, wh = C.camera_info_to_K(_info())
    np.testing.assert_allclose(K_rect, make_K(700, 710, 630, 470))
    assert wh == (1280, 960)
    K_raw, wh_raw = C.camera_info_to_K(_info(), rectified=False)
    np.testing.assert_allclose(K_raw, make_K(800, 820, 640, 480))
    assert wh_raw == (1280, 960)


def test_binning_and_roi_known_answer():
    msg = _info(binning=(2, 2), roi=(100, 60, 800, 600))
    K, wh = C.camera_info_to_K(msg, rectified=False)
    # image_geometry: fx /= bx, cx = (cx - x_offset) / bx (docs/conventions.md)
    np.testing.assert_allclose(K, make_K(400.0, 410.0, 270.0, 210.0))
    assert wh == (400, 300)
    K_rect, _ = C.camera_info_to_K(msg, rectified=True)
    np.testing.assert_allclose(K_rect, make_K(350.0, 355.0, 265.0, 205.0))
    # A point seen at raw pixel (u, v) lands at ((u - x0) / bx, (v - y0) / by) in the published image.
    p = np.array([[1.2, -0.4, 9.0]])
    uv_raw, _ = project(make_K(800, 820, 640, 480), p)
    uv, _ = project(K, p)
    np.testing.assert_allclose(uv[0], [(uv_raw[0, 0] - 100) / 2, (uv_raw[0, 1] - 60) / 2])


def test_binning_zero_means_one_and_asymmetric_binning():
    K, wh = C.camera_info_to_K(_info(binning=(0, 4)), rectified=False)
    np.testing.assert_allclose(K, make_K(800.0, 205.0, 640.0, 120.0))
    assert wh == (1280, 240)


def test_survives_cdr_round_trip():
    ts = typestore()
    msg = ts.deserialize_cdr(ts.serialize_cdr(_info(binning=(2, 2)), M.MSGTYPE_CAMERA_INFO), M.MSGTYPE_CAMERA_INFO)
    K, wh = C.camera_info_to_K(msg)
    np.testing.assert_allclose(K, make_K(350, 355, 315, 235))
    assert wh == (640, 480)


def test_uncalibrated_info_is_rejected_naming_the_field():
    msg = _info()
    msg.k = np.zeros(9)
    with pytest.raises(InputError, match=r"CameraInfo\.k\[0\] \(fx\) is 0: the camera is uncalibrated"):
        C.camera_info_to_K(msg, rectified=False)
    with pytest.raises(InputError, match=r"CameraInfo\.k\[0\]"):
        C.camera_info_to_K(msg, rectified=True)
    msg = _info()
    msg.p = np.zeros(12)
    with pytest.raises(InputError, match=r"CameraInfo\.p\[0\]"):
        C.camera_info_to_K(msg, rectified=True)
    np.testing.assert_allclose(C.camera_info_to_K(msg, rectified=False)[0][0, 0], 800.0)


def test_image_size_mismatch_is_rejected():
    msg = _info(binning=(2, 2))
    K = C.camera_info_for_image(msg, (640, 480))
    assert K[0, 0] == 350.0
    with pytest.raises(InputError, match=r"CameraInfo\.width/height \(after binning/ROI\) is 640x480 but the image is 1280x960"):
        C.camera_info_for_image(msg, (1280, 960))
