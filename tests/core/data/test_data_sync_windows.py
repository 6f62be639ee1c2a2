"""Known answers for stamp matching, pose interpolation, scene splitting and windows."""

import numpy as np
import pytest

from skyeye_core.data import (
    PoseTrack,
    Window,
    WindowConfig,
    build_pose_track,
    build_windows,
    clean_stamps,
    implicit_windows,
    match_stamps,
    pose_from_xyz_quat,
    split_scenes,
)
from skyeye_core.data.sync import IN_GAP, NOT_COVERED
from skyeye_core.data.windows import windows_from_json, windows_to_json
from skyeye_core.geometry import R_to_rpy, make_T, rpy_to_R

MS = 1_000_000


def test_interpolation_halfway_between_two_poses():
    T0 = make_T(rpy_to_R(0, 0, 0.0), [0.0, 0.0, 0.0])
    T1 = make_T(rpy_to_R(0, 0, np.deg2rad(90)), [2.0, 4.0, 0.0])
    track = PoseTrack(np.array([0, 100 * MS], np.int64), np.stack([T0, T1]), max_gap_ns=200 * MS)
    T, why = track.interpolate(50 * MS)
    assert why == ""
    assert T[:3, 3] == pytest.approx([1.0, 2.0, 0.0])
    assert np.rad2deg(R_to_rpy(T[:3, :3])[2]) == pytest.approx(45.0)
    T, _ = track.interpolate(25 * MS)  # a quarter of the way: SLERP gives a quarter of the angle
    assert np.rad2deg(R_to_rpy(T[:3, :3])[2]) == pytest.approx(22.5)
    assert T[:3, 3] == pytest.approx([0.5, 1.0, 0.0])


def test_interpolation_never_extrapolates_or_crosses_gaps():
    T = np.stack([np.eye(4)] * 3)
    track = PoseTrack(np.array([0, 100, 1000], np.int64) * MS, T, max_gap_ns=200 * MS)
    assert track.interpolate(-1)[1] == NOT_COVERED
    assert track.interpolate(1000 * MS + 1)[1] == NOT_COVERED
    assert track.interpolate(500 * MS)[1] == IN_GAP
    assert track.interpolate(100 * MS)[0] is not None  # exactly on a sample
    assert track.gaps() == [(100 * MS, 1000 * MS)]


def test_build_pose_track_drops_bad_and_duplicate_samples():
    good = np.eye(4)
    nan = np.eye(4)
    nan[0, 3] = np.nan
    skew = np.eye(4)
    skew[0, 1] = 0.5  # not a rotation
    stamps = np.array([30, 10, 20, 20, 40, 50], np.int64)
    track, counts = build_pose_track(stamps, np.stack([good, good, good, good, nan, skew]), max_gap_ns=100)
    assert track.stamps_ns.tolist() == [10, 20, 30]
    assert counts == {"duplicate": 1, "out_of_order": 1, "invalid": 2}


def test_pose_from_xyz_quat_rejects_non_unit_and_nan():
    T = pose_from_xyz_quat([1, 2, 3], [0, 0, np.sin(np.pi / 4), np.cos(np.pi / 4)])
    assert T[:3, 3].tolist() == [1, 2, 3]
    assert T[:3, :3] @ np.array([1, 0, 0]) == pytest.approx([0, 1, 0])
    with pytest.raises(ValueError, match="norm"):
        pose_from_xyz_quat([0, 0, 0], [0, 0, 0, 2.0])
    with pytest.raises(ValueError, match="not finite"):
        pose_from_xyz_quat([np.inf, 0, 0], [0, 0, 0, 1.0])


def test_clean_stamps_sorts_and_drops_duplicates():
    keep, rep = clean_stamps(np.array([5, 3, 3, 9, 7], np.int64))
    assert keep.tolist() == [1, 0, 4, 3]
    assert (rep.duplicates, rep.out_of_order) == (1, 2)


def test_match_stamps_exact_and_with_tolerance():
    imgs = np.array([100, 200, 300, 400], np.int64)
    labels = np.array([300, 100, 250], np.int64)
    assert match_stamps(imgs, labels).tolist() == [1, -1, 0, -1]
    # tolerance 60: 250 is nearest to 200 and 300; 300 already matched exactly, so 250 -> 200
    assert match_stamps(imgs, labels, tol_ns=60).tolist() == [1, 2, 0, -1]


def test_gap_creates_two_scenes_and_no_window_crosses_it():
    stamps = np.concatenate([np.arange(20) * 100, 10_000 + np.arange(20) * 100]).astype(np.int64) * MS
    scene = split_scenes(stamps, np.zeros(40, int), image_gap_ns=1000 * MS)
    assert scene.tolist() == [0] * 20 + [1] * 20
    windows = build_windows(scene, np.ones(40, bool), WindowConfig())
    assert len(windows) == 40
    for w in windows:
        frames = (w.t0,) + w.implicit + w.pseudolabel
        assert len({int(scene[i]) for i in frames}) == 1
    full = implicit_windows(windows)
    assert [w.t0 for w in full] == list(range(10)) + list(range(20, 30))
    assert full[0].implicit == (0, 2, 4, 6, 8, 10)
    w25 = next(w for w in windows if w.t0 == 25)
    assert w25.pseudolabel == tuple(range(20, 40))  # t0-5 ... clipped at the scene end


def test_scene_splits_at_bag_and_odometry_gap():
    stamps = np.arange(10, dtype=np.int64) * 100 * MS
    bag = np.array([0] * 5 + [1] * 5)
    scene = split_scenes(stamps, bag, image_gap_ns=10**12, odom_gaps_ns={1: [(720 * MS, 760 * MS)]})
    assert scene.tolist() == [0] * 5 + [1] * 3 + [2] * 2


def test_windows_count_offsets_in_labelled_frames():
    labelled = np.array([i % 2 == 0 for i in range(30)])  # every other frame labelled
    ws = build_windows(np.zeros(30, int), labelled, WindowConfig(implicit_offsets=(0, 2), pseudolabel_before=1, pseudolabel_after=2))
    w = next(w for w in ws if w.t0 == 4)
    assert w.implicit == (4, 8)
    assert w.pseudolabel == (2, 4, 6, 8)
    assert all(labelled[i] for i in w.pseudolabel)
    back, cfg = windows_from_json(windows_to_json(ws, WindowConfig(implicit_offsets=(0, 2))))
    assert back == ws and cfg.implicit_offsets == (0, 2)
    assert isinstance(back[0], Window)


def test_window_config_rejects_bad_offsets():
    with pytest.raises(ValueError):
        WindowConfig(implicit_offsets=(1, 2))
    with pytest.raises(ValueError):
        WindowConfig(implicit_offsets=(0, 4, 2))
