"""kitti360-to-bag on a fixture in the exact KITTI-360 layout, then `skyeye extract`: poses, intrinsics, labels, BEV GT."""

import numpy as np
import pytest
from k360_fixture import BLOCK_POLE, FIRST_STAMP_NS, R_RECT

from skyeye_core.classes import bev_id
from skyeye_core.data import Extract
from skyeye_core.geometry import interpolate_T, inv_T, resize_intrinsics, tensor_to_picture, transform_points
from skyeye_ros.bag import BagReader
from skyeye_ros.convert import camera_info_to_K, compressed_to_numpy, image_to_numpy, occupancy_to_bev
from skyeye_ros.kitti360 import kitti360_to_bag


def _devkit_cam_poses(root, seq):
    """Rectified camera-0 poses the devkit way (CameraPerspective: pose @ camToPose @ inv(R_rect)), from the text."""
    vals = {}
    for line in (root / "calibration" / "perspective.txt").read_text().splitlines():
        k, _, v = line.partition(":")
        vals[k] = v.split()
    R_rect = np.eye(4)
    R_rect[:3, :3] = np.array(vals["R_rect_00"], float).reshape(3, 3)
    line = (root / "calibration" / "calib_cam_to_pose.txt").read_text().splitlines()[0]
    assert line.startswith("image_00:")
    cam_to_pose = np.vstack([np.array(line.split()[1:], float).reshape(3, 4), [0, 0, 0, 1]])
    poses = np.loadtxt(root / "data_poses" / seq / "poses.txt")
    out = {}
    for row in poses:
        P = np.vstack([row[1:].reshape(3, 4), [0, 0, 0, 1]])
        out[int(row[0])] = P @ cam_to_pose @ np.linalg.inv(R_rect)
    return out, np.array(vals["P_rect_00"], float).reshape(3, 4)


def test_summary_counts_posed_interpolated_and_dropped_frames(conv):
    fx, s, _ = conv
    assert (s["image_frames"], s["written"], s["posed"], s["interpolated"]) == (10, 8, 6, 2)
    assert s["dropped_outside_posed_range"] == 2 and s["dropped_no_pose"] == 0  # frames 0 and 9
    assert s["labelled"] == 6 and s["bev_gt"] == 2  # labelled 2..6, 8 (0 and 9 are dropped; 1 and 7 unlabelled)
    assert s["cross_check"]["frames"] == 6 and s["cross_check"]["max_translation_m"] < 1e-6


def test_extract_reproduces_stamps_intrinsics_and_relative_poses(conv):
    fx, _, d = conv
    ex = Extract(d / "ex")
    cams, P = _devkit_cam_poses(fx.root, fx.seq)
    assert len(ex) == 8 and ex.image_wh == fx.size_wh
    assert np.array_equal(ex.K, P[:, :3])  # exactly the P_rect_00 of perspective.txt
    frames = list(range(1, 9))
    assert [f.stamp_ns for f in ex.frames] == [fx.stamps_ns[f] for f in frames]
    assert ex.frames[0].stamp_ns == FIRST_STAMP_NS + 100_000_000 + 37 % 11 * 1000  # timestamps.txt read as UTC
    T = {f: rec.T_odom_cam for f, rec in zip(frames, ex.frames)}
    for f in (2, 3, 5, 6, 8):  # posed frames: relative poses of the devkit chain within 1e-6
        D = inv_T(T[f]) @ T[1] - np.linalg.inv(cams[f]) @ cams[1]
        assert np.abs(D).max() < 1e-6
    for f, (a, b) in ((4, (3, 5)), (7, (6, 8))):  # interpolated: SLERP in time between the posed neighbours
        alpha = (fx.stamps_ns[f] - fx.stamps_ns[a]) / (fx.stamps_ns[b] - fx.stamps_ns[a])
        want = interpolate_T(inv_T(cams[1]) @ cams[a], inv_T(cams[1]) @ cams[b], alpha)
        assert np.abs(inv_T(T[1]) @ T[f] - want).max() < 1e-6
        truth = inv_T(fx.T_simodom_cam[1]) @ fx.T_simodom_cam[f]  # and close to the simulator's true pose
        assert np.linalg.norm((inv_T(T[1]) @ T[f])[:3, 3] - truth[:3, 3]) < 0.02


def test_frames_follow_ros_conventions(conv):
    fx, _, d = conv
    ex = Extract(d / "ex")
    Tbc = ex.T_base_cam
    assert Tbc[2, 3] == pytest.approx(1.55, abs=1e-9)  # base_link on the road under the camera
    assert Tbc[:3, 2] @ [1, 0, 0] > 0.99 and Tbc[:3, 0] @ [0, -1, 0] > 0.99  # optical z forward, x to the right
    T_odom_base0 = ex.frames[0].T_odom_cam @ inv_T(Tbc)
    assert np.abs(T_odom_base0[:3, 3]).max() < 1e-9 and T_odom_base0[1, 0] == pytest.approx(0, abs=1e-9)
    for rec in ex.frames:  # odom keeps the world's z up: the flat simulated road stays level
        assert (rec.T_odom_cam @ inv_T(Tbc))[:3, 2] @ [0, 0, 1] > 0.9999
    # R_rect_00 really is applied: without it the camera would be turned by its 0.4 deg
    assert np.degrees(np.arccos((np.trace(R_RECT) - 1) / 2)) > 0.3


def test_images_and_labels_survive_exactly(conv):
    fx, _, d = conv
    ex = Extract(d / "ex")
    for k, f in enumerate(range(1, 9)):
        assert np.array_equal(ex.rgb(k), fx.rgb[f])
        lab = ex.fv_semantic(k)
        if f in fx.labelled:
            assert np.array_equal(lab, fx.fv_expected[f])
            assert np.all(lab[BLOCK_POLE] == 255)  # pole is no SkyEye class
        else:
            assert lab is None and not ex.frames[k].labelled


def test_sideways_bev_mask_lands_with_the_right_orientation(conv):
    fx, _, d = conv
    ex = Extract(d / "ex")
    k = 3 - 1  # frame 3
    gt = ex.bev_gt(k)
    assert ex.manifest["grid_name"] == "paper" and np.array_equal(gt, fx.bev_tensor[3])
    car, truck, road = bev_id("car"), bev_id("truck"), bev_id("road")
    assert gt[650, 50] == car and gt[20, 740] == truck and gt[100, 380] == road  # car far-left, truck near-right
    pic = tensor_to_picture(gt)  # forward up, left on the left
    assert pic[10, 10] == car and pic[-10, -10] == truck
    assert gt[703, 0] == bev_id("building") and gt[703, 1] == car  # the single leftmost row of the mask
    with BagReader([d / "bag"]) as r:
        msgs = [m for _, _, _, m in r.messages(["/bev/ground_truth"])]
    bev, info = occupancy_to_bev(msgs[0])
    assert info["frame_id"] == "camera_optical_frame" and np.array_equal(bev.view(np.uint8), fx.bev_tensor[3])
    # the car cells lie left (optical x < 0), far ahead and on the road 1.55 m below the camera
    occ_rows, occ_cols = np.nonzero(np.asarray(msgs[0].data, np.int8).reshape(info["height"], info["width"]) == car)
    res = info["resolution"]
    p = transform_points(info["T_frame_occgrid"], np.c_[(occ_cols + 0.5) * res, (occ_rows + 0.5) * res, 0 * occ_rows])
    assert p[:, 0].max() < -28.57 + 100 * res + 1e-6 and p[:, 2].min() > 600 * res - 1e-6
    assert np.allclose(p[:, 1], 1.55)


def test_no_interpolate_frame_range_size_and_compressed(conv, tmp_path):
    fx, _, _ = conv
    s = kitti360_to_bag(fx.root, fx.seq, tmp_path / "b", frames="2:8", size_wh=(176, 48), compressed=True,
                        interpolate=False, log=lambda *a: None)
    assert (s["written"], s["dropped_no_pose"], s["interpolated"]) == (4, 2, 0)  # 2, 3, 5, 6; 4 and 7 dropped
    with BagReader([tmp_path / "b"]) as r:
        assert set(r.topics) == {"/tf_static", "/camera/camera_info", "/camera/image_raw/compressed", "/odom",
                                 "/camera/semantic"}
        info = next(m for _, _, _, m in r.messages(["/camera/camera_info"]))
        img = next(m for _, _, _, m in r.messages(["/camera/image_raw/compressed"]))
        sem = [m for _, _, _, m in r.messages(["/camera/semantic"])]
    K, wh = camera_info_to_K(info)
    np.testing.assert_allclose(K, resize_intrinsics(_devkit_cam_poses(fx.root, fx.seq)[1][:, :3], (352, 96), (176, 48)))
    assert wh == (176, 48) and compressed_to_numpy(img).shape == (48, 176, 3)
    lab = image_to_numpy(sem[0])
    assert lab.shape == (48, 176) and np.array_equal(lab, fx.fv_expected[2][::2, ::2])  # cv2 nearest: pixel 2i


def test_odometry_twist_matches_the_simulated_speed(conv):
    fx, _, d = conv
    with BagReader([d / "bag"]) as r:
        odo = [m for _, _, _, m in r.messages(["/odom"])]
    assert [o.child_frame_id for o in odo] == ["base_link"] * 8 and odo[0].header.frame_id == "odom"
    for f, o in zip(range(1, 9), odo):
        v = np.array([o.twist.twist.linear.x, o.twist.twist.linear.y, o.twist.twist.linear.z])
        want = fx.twist_linear[f]
        assert np.linalg.norm(want) > 1.0 and np.linalg.norm(v - want) < 0.03 * np.linalg.norm(want) + 0.02
