"""Sample bag with every message type SkyEye uses, and a field-by-field message comparison.

(A uniquely named module: several test directories have a conftest.py.)
"""

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from skyeye_core.geometry import R_BASE_CAM_OPTICAL, GridSpec, make_K, make_T, rpy_to_R
from skyeye_ros import convert as C
from skyeye_ros.bag import BagWriter
from skyeye_ros.bag import messages as M

TINY_GRID = GridSpec(x_min_m=-2.0, y_min_m=-1.0, z_min_m=0.0, voxel_m=0.5, num_x=8, num_y=4, num_z=8, bev_subdiv=2)
T0_NS = 1_700_000_000_123_456_789
FRAME_DT_NS = 100_000_000  # 10 Hz camera
ODOM_DT_NS = 50_000_000  # 20 Hz odometry
NUM_FRAMES = 5
IMAGE_WH = (32, 24)
LOG_DELAY_NS = 3_000_000  # receive time lags the header stamp by 3 ms
K = make_K(30.0, 30.0, 15.5, 11.5)
T_BASE_CAMLINK = make_T(np.eye(3), [1.5, 0.0, 1.4])
T_CAMLINK_OPT = make_T(R_BASE_CAM_OPTICAL @ rpy_to_R(0.0, 0.0, 0.0), [0.0, 0.0, 0.0])


@dataclass
class SampleBag:
    path: object
    written: list = field(default_factory=list)  # (topic, msgtype, log_ns, msg) in write order
    counts: dict = field(default_factory=dict)


def write_sample_bag(path, rng=None) -> SampleBag:
    rng = rng or np.random.default_rng(1)
    out = SampleBag(path)
    W, H = IMAGE_WH
    items = [("/tf_static", M.MSGTYPE_TF, T0_NS, M.tf_message([
        (T_BASE_CAMLINK, "base_link", "camera_link", T0_NS),
        (T_CAMLINK_OPT, "camera_link", "camera_optical_frame", T0_NS),
    ]))]
    for i in range(NUM_FRAMES):
        t = T0_NS + i * FRAME_DT_NS
        rgb = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
        sem = rng.integers(0, 10, (H, W), dtype=np.uint8)
        depth = rng.random((H, W), dtype=np.float32) * 50
        bev = rng.integers(0, 8, TINY_GRID.bev_shape_zx, dtype=np.uint8)
        bev[:2] = 255
        occ = C.bev_to_occupancy_fields(bev, TINY_GRID, camera_height_m=1.4)
        items += [
            ("/camera/image_raw", M.MSGTYPE_IMAGE, t, M.image_msg(rgb, "rgb8", t, "camera_optical_frame")),
            ("/camera/image_raw/compressed", M.MSGTYPE_COMPRESSED_IMAGE, t,
             M.compressed_image_msg(rgb, t, "camera_optical_frame", fmt="jpeg", quality=80)),
            ("/camera/camera_info", M.MSGTYPE_CAMERA_INFO, t, M.camera_info_msg(K, W, H, t, "camera_optical_frame")),
            ("/camera/semantic", M.MSGTYPE_IMAGE, t, M.image_msg(sem, "mono8", t, "camera_optical_frame")),
            ("/camera/depth", M.MSGTYPE_IMAGE, t, M.image_msg(depth, "32FC1", t, "camera_optical_frame")),
            ("/bev/ground_truth", M.MSGTYPE_OCCUPANCY_GRID, t, M.occupancy_grid_msg(occ, t, "camera_optical_frame")),
        ]
    for j in range(2 * NUM_FRAMES):
        t = T0_NS + j * ODOM_DT_NS
        T = make_T(rpy_to_R(0.0, 0.0, 0.01 * j), [0.5 * j, 0.02 * j, 0.0])
        items.append(("/odom", M.MSGTYPE_ODOMETRY, t, M.odometry_msg(T, t, twist_linear=[10.0, 0, 0], twist_angular=[0, 0, 0.1])))
        items.append(("/tf", M.MSGTYPE_TF, t, M.tf_message([(T, "odom", "base_link", t)])))
    with BagWriter(path) as bag:
        for topic, msgtype, t, msg in items:
            log_ns = t + LOG_DELAY_NS
            bag.write(topic, msgtype, msg, log_ns)
            out.written.append((topic, msgtype, log_ns, msg))
        out.counts = dict(bag.counts)
    return out


def assert_msg_equal(a, b, where="msg"):
    """Field-by-field equality of two rosbags messages (arrays compared exactly)."""
    assert type(a).__name__ == type(b).__name__, where
    if dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            assert_msg_equal(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape, where
        np.testing.assert_array_equal(a, b, err_msg=where)
    elif isinstance(a, list):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            assert_msg_equal(x, y, f"{where}[{i}]")
    else:
        assert a == b, where
