"""``skyeye simulate`` / record_drive: every topic, consistent stamps, round trips, determinism, bad input."""

import hashlib
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest
import yaml

from skyeye_core.classes import FV_SKY
from skyeye_core.geometry import PAPER_GRID
from skyeye_core.sim import SMALL_TOWN, generate_world, render_frame, simulate_drive
from skyeye_ros.bag import BagReader, header_stamp_ns, static_transforms
from skyeye_ros.cli import main
from skyeye_ros.convert import camera_info_to_K, compressed_to_numpy, image_to_numpy, occupancy_to_bev, pose_to_T
from skyeye_ros.sim_record import depth_to_16uc1, record_drive

SIZE = (176, 48)
FRAMES = 6


@pytest.fixture(scope="module")
def small_cfg_yaml(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("cfg") / "small_town.yaml"
    p.write_text(yaml.safe_dump({k: v for k, v in asdict(SMALL_TOWN).items() if k in ("town", "population")}))
    return p


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    out = tmp_path_factory.mktemp("bags") / "drive"
    summary = record_drive(out, FRAMES, SIZE, seed=5, pitch_deg=1.5, config=SMALL_TOWN)
    with BagReader(out) as r:
        msgs = list(r.messages())
        topics = {k: v.count for k, v in r.topics.items()}
    return out, summary, msgs, topics


def _by_topic(msgs):
    out = {}
    for topic, _msgtype, log_ns, msg in msgs:
        out.setdefault(topic, []).append((log_ns, msg))
    return out


def test_every_topic_present_with_consistent_stamps(bag):
    _, summary, msgs, topics = bag
    per_frame = ["/camera/image_raw", "/camera/camera_info", "/camera/semantic", "/camera/depth", "/odom", "/bev/ground_truth"]
    assert topics == {**{t: FRAMES for t in per_frame}, "/tf_static": 1}
    by = _by_topic(msgs)
    stamps = [header_stamp_ns(m) for _, m in by["/camera/image_raw"]]
    assert stamps == [1_700_000_000_000_000_000 + k * 100_000_000 for k in range(FRAMES)]
    for t in per_frame:
        assert [header_stamp_ns(m) for _, m in by[t]] == stamps
        assert [log for log, _ in by[t]] == stamps  # log time = header stamp
    for t in ("/camera/image_raw", "/camera/camera_info", "/camera/semantic", "/camera/depth", "/bev/ground_truth"):
        assert all(m.header.frame_id == "camera_optical_frame" for _, m in by[t])
    assert by["/odom"][0][1].header.frame_id == "odom" and by["/odom"][0][1].child_frame_id == "base_link"


def test_payloads_round_trip_to_the_rendered_frames(bag):
    _, summary, msgs, _ = bag
    by = _by_topic(msgs)
    drive = simulate_drive(5, FRAMES, SIZE, pitch_deg=1.5, config=SMALL_TOWN)
    K, wh = camera_info_to_K(by["/camera/camera_info"][0][1])
    np.testing.assert_allclose(K, drive.K)
    assert wh == SIZE
    with BagReader(bag[0]) as r:
        tf = static_transforms(r)
    np.testing.assert_allclose(tf[("base_link", "camera_optical_frame")], drive.T_base_cam, atol=1e-9)
    for k in (0, FRAMES - 1):
        fr = drive.render(k)
        assert np.array_equal(image_to_numpy(by["/camera/image_raw"][k][1]), fr.rgb)
        assert np.array_equal(image_to_numpy(by["/camera/semantic"][k][1]), fr.fv_labels)
        assert np.array_equal(image_to_numpy(by["/camera/depth"][k][1]), fr.depth_m)
        bev, _ = occupancy_to_bev(by["/bev/ground_truth"][k][1])
        assert np.array_equal(bev.astype(np.uint8), fr.bev_gt)  # -1 -> 255
        np.testing.assert_allclose(pose_to_T(by["/odom"][k][1].pose.pose), fr.T_odom_base, atol=1e-9)


def test_bag_poses_reproduce_the_rendered_camera(bag):
    """Odometry pose x /tf_static extrinsics = the camera pose the renderer used (same depth image)."""
    out, _, msgs, _ = bag
    by = _by_topic(msgs)
    with BagReader(out) as r:
        T_base_cam = static_transforms(r)[("base_link", "camera_optical_frame")]
    K, wh = camera_info_to_K(by["/camera/camera_info"][0][1])
    world = generate_world(5, SMALL_TOWN)
    k = FRAMES - 1
    T_odom_cam = pose_to_T(by["/odom"][k][1].pose.pose) @ T_base_cam
    fr = render_frame(world, T_odom_cam, K, wh, k * 0.1)
    depth_bag = image_to_numpy(by["/camera/depth"][k][1])
    assert np.max(np.abs(fr.depth_m - depth_bag)) < 1e-3
    # BEV grid origin: cell (0, 0) = near-right corner on the ground, 1.55 m below the camera.
    info = by["/bev/ground_truth"][k][1].info
    assert info.width == PAPER_GRID.bev_shape_zx[0] and info.height == PAPER_GRID.bev_shape_zx[1]
    o = np.array([info.origin.position.x, info.origin.position.y, info.origin.position.z])
    o_base = T_base_cam[:3, :3] @ o + T_base_cam[:3, 3]
    np.testing.assert_allclose(o_base, [1.2 + PAPER_GRID.z_min_m, -PAPER_GRID.x_max_m, 0.0], atol=1e-6)


def test_compressed_16uc1_and_histograms(tmp_path):
    out = tmp_path / "c"
    s = record_drive(out, 3, SIZE, seed=5, compressed=True, depth_format="16UC1", config=SMALL_TOWN)
    with BagReader(out) as r:
        by = _by_topic(list(r.messages()))
    assert "/camera/image_raw/compressed" in by and "/camera/image_raw" not in by
    rgb = compressed_to_numpy(by["/camera/image_raw/compressed"][0][1])
    fr = simulate_drive(5, 3, SIZE, config=SMALL_TOWN).render(0)
    assert rgb.shape == fr.rgb.shape and np.mean(np.abs(rgb.astype(float) - fr.rgb)) < 6.0
    d = image_to_numpy(by["/camera/depth"][0][1])
    assert d.dtype == np.uint16 and np.array_equal(d, depth_to_16uc1(fr.depth_m))
    assert np.all(d[fr.fv_labels == FV_SKY] == 0)
    assert sum(s["fv_histogram"].values()) == 3 * SIZE[0] * SIZE[1]
    assert sum(s["bev_histogram"].values()) == 3 * PAPER_GRID.bev_shape_zx[0] * PAPER_GRID.bev_shape_zx[1]


def test_depth_to_16uc1_known_values():
    np.testing.assert_array_equal(depth_to_16uc1(np.array([0.0, 1.2344, 65.535, 65.6, 1e4])), [0, 1234, 65535, 0, 0])


def _digest(path: Path) -> str:
    h = hashlib.sha256()
    for f in sorted(path.rglob("*")):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def test_cli_is_deterministic_and_seed_dependent(tmp_path, small_cfg_yaml):
    args = ["simulate", "--frames", "3", "--size", "176x48", "--config", str(small_cfg_yaml), "--quiet"]
    for d in ("a", "b", "c"):
        (tmp_path / d).mkdir()
    assert main(args + ["--out", str(tmp_path / "a" / "bag"), "--seed", "2"]) == 0
    assert main(args + ["--out", str(tmp_path / "b" / "bag"), "--seed", "2"]) == 0
    assert main(args + ["--out", str(tmp_path / "c" / "bag"), "--seed", "3"]) == 0
    assert _digest(tmp_path / "a" / "bag") == _digest(tmp_path / "b" / "bag")
    assert _digest(tmp_path / "a" / "bag") != _digest(tmp_path / "c" / "bag")


@pytest.mark.parametrize("extra, needle", [
    (["--frames", "0"], "--frames"),
    (["--frames", "2", "--size", "0x10"], "size"),
    (["--frames", "2", "--size", "1408x100"], "aspect"),
    (["--frames", "2", "--size", "abc"], "--size"),
    (["--frames", "2", "--seed", "-1"], "--seed"),
])
def test_cli_bad_arguments_fail_with_one_line(tmp_path, capsys, extra, needle):
    out = tmp_path / "bag"
    assert main(["simulate", "--out", str(out), "--quiet"] + extra) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("skyeye simulate: error:") and needle in err and "\n" not in err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_cli_refuses_existing_output_and_unwritable_places(tmp_path, capsys, small_cfg_yaml):
    out = tmp_path / "bag"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    assert main(["simulate", "--out", str(out), "--frames", "2", "--quiet"]) == 1
    assert "exists" in capsys.readouterr().err and (out / "keep.txt").exists()
    assert main(["simulate", "--out", str(tmp_path / "missing" / "bag"), "--frames", "2", "--quiet"]) == 1
    assert "does not exist" in capsys.readouterr().err
    afile = tmp_path / "afile"
    afile.write_text("")
    assert main(["simulate", "--out", str(afile / "bag"), "--frames", "2", "--quiet"]) == 1
    capsys.readouterr()
    # --overwrite replaces it with a complete bag; nothing partial is left beside it.
    assert main(["simulate", "--out", str(out), "--frames", "2", "--size", "176x48", "--config", str(small_cfg_yaml),
                 "--overwrite", "--quiet"]) == 0
    assert not (out / "keep.txt").exists() and (out / "metadata.yaml").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "bag"]
