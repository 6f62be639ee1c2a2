"""rclpy interop: CDR bytes cross between rosbags and rclpy; convert works on rclpy messages."""

import numpy as np
import pytest

rclpy_serialization = pytest.importorskip("rclpy.serialization")
sensor_msgs = pytest.importorskip("sensor_msgs.msg")
nav_msgs = pytest.importorskip("nav_msgs.msg")
geometry_msgs = pytest.importorskip("geometry_msgs.msg")

from rosio_samples import assert_msg_equal  # noqa: E402
from test_rosio_image import SAMPLES  # noqa: E402

from skyeye_core.geometry import LITE_GRID, make_K, make_T, rpy_to_R  # noqa: E402
from skyeye_ros import convert as C  # noqa: E402
from skyeye_ros.bag import messages as M  # noqa: E402
from skyeye_ros.bag import typestore  # noqa: E402

T = make_T(rpy_to_R(0.1, -0.2, 0.3), [1.0, -2.0, 0.5])


def _rosbags_samples():
    bev = np.full(LITE_GRID.bev_shape_zx, 255, np.uint8)
    bev[300, 20] = 6
    occ = C.bev_to_occupancy_fields(bev, LITE_GRID, camera_height_m=1.5)
    tf = M.tf_message([(T, "base_link", "camera_optical_frame", 77)]).transforms[0]
    return [
        (M.MSGTYPE_IMAGE, sensor_msgs.Image, M.image_msg(SAMPLES["rgb8"], "rgb8", 1_500_000_001, "cam")),
        (M.MSGTYPE_IMAGE, sensor_msgs.Image, M.image_msg(SAMPLES["32FC1"], "32FC1", 3, "cam")),
        (M.MSGTYPE_COMPRESSED_IMAGE, sensor_msgs.CompressedImage, M.compressed_image_msg(SAMPLES["rgb8"], 4, "cam", fmt="png")),
        (M.MSGTYPE_CAMERA_INFO, sensor_msgs.CameraInfo, M.camera_info_msg(make_K(30, 31, 15.5, 11.5), 32, 24, 5, "cam")),
        (M.MSGTYPE_ODOMETRY, nav_msgs.Odometry, M.odometry_msg(T, 6, twist_linear=[1, 2, 3], twist_angular=[0, 0, 0.5])),
        (M.MSGTYPE_OCCUPANCY_GRID, nav_msgs.OccupancyGrid, M.occupancy_grid_msg(occ, 7, "base_link")),
        ("geometry_msgs/msg/TransformStamped", geometry_msgs.TransformStamped, tf),
    ]


@pytest.mark.parametrize("idx", range(7))
def test_cdr_crosses_between_rosbags_and_rclpy(idx):
    msgtype, rcl_cls, msg = _rosbags_samples()[idx]
    ts = typestore()
    raw = ts.serialize_cdr(msg, msgtype)
    rcl = rclpy_serialization.deserialize_message(bytes(raw), rcl_cls)
    assert rcl.header.stamp.sec * 10**9 + rcl.header.stamp.nanosec == C.stamp_to_ns(msg.header.stamp)
    raw_rcl = rclpy_serialization.serialize_message(rcl)
    back = ts.deserialize_cdr(raw_rcl, msgtype)
    assert_msg_equal(ts.deserialize_cdr(raw, msgtype), back, msgtype)  # float32 fields rounded alike
    # (The bytes themselves may differ: fastcdr leaves alignment padding uninitialised.)


def test_convert_functions_on_rclpy_images_match_rosbags():
    for enc, arr in SAMPLES.items():
        rcl = C.fill_image_msg(sensor_msgs.Image(), C.numpy_to_image_fields(arr, enc))
        out = C.image_to_numpy(rcl)
        np.testing.assert_array_equal(out, arr, err_msg=enc)
        np.testing.assert_array_equal(out, C.image_to_numpy(M.image_msg(arr, enc, 0, "cam")), err_msg=enc)
    rcl = C.fill_image_msg(sensor_msgs.Image(), C.numpy_to_image_fields(SAMPLES["bgr8"], "bgr8"))
    np.testing.assert_array_equal(C.image_to_rgb(rcl), SAMPLES["bgr8"][..., ::-1])


def test_convert_compressed_camera_info_occupancy_on_rclpy():
    f = C.encode_compressed(SAMPLES["rgb8"], fmt="png")
    cmsg = sensor_msgs.CompressedImage(format=f["format"], data=f["data"])
    np.testing.assert_array_equal(C.compressed_to_numpy(cmsg), SAMPLES["rgb8"])

    info = sensor_msgs.CameraInfo(width=1280, height=960, binning_x=2, binning_y=2)
    info.k = [800.0, 0.0, 640.0, 0.0, 820.0, 480.0, 0.0, 0.0, 1.0]
    info.p = [700.0, 0.0, 630.0, 0.0, 0.0, 710.0, 470.0, 0.0, 0.0, 0.0, 1.0, 0.0]
    info.roi.x_offset, info.roi.y_offset, info.roi.width, info.roi.height = 100, 60, 800, 600
    K, wh = C.camera_info_to_K(info, rectified=False)
    np.testing.assert_allclose(K, make_K(400.0, 410.0, 270.0, 210.0))
    assert wh == (400, 300)

    bev = np.full(LITE_GRID.bev_shape_zx, 255, np.uint8)
    bev[300, 20] = 6
    fields = C.bev_to_occupancy_fields(bev, LITE_GRID, camera_height_m=1.5)
    grid = C.fill_occupancy_msg(nav_msgs.OccupancyGrid(), fields)
    back, ginfo = C.occupancy_to_bev(grid)
    np.testing.assert_array_equal(back.view(np.uint8), bev)
    np.testing.assert_allclose(ginfo["T_frame_occgrid"], fields["T_frame_occgrid"], atol=1e-12)
    assert isinstance(grid.data, type(nav_msgs.OccupancyGrid().data))  # still rclpy's own container

    odom = rclpy_serialization.deserialize_message(
        bytes(typestore().serialize_cdr(M.odometry_msg(T, 0), M.MSGTYPE_ODOMETRY)), nav_msgs.Odometry)
    np.testing.assert_allclose(C.pose_to_T(odom.pose.pose), T, atol=1e-12)
