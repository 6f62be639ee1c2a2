"""skyeye extract on tiny hand-made bags: poses, labels, scenes, bad input, resume, shards."""

import errno
import json
import subprocess
import sys

import numpy as np
import pytest
from xt_bagmaker import T_BASE_CAM, WH, K, T_odom_base, image_of, labels_of, make_bag

from skyeye_core.data import Extract, ExtractConfig
from skyeye_core.errors import InputError
from skyeye_ros.cli import main as cli_main
from skyeye_ros.extract import extract

QUIET = dict(progress=False, log=lambda *a: None)


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    path, stamps = make_bag(tmp_path_factory.mktemp("bags") / "drive", n=48, label_every=2, gap_after=23)
    return path, stamps


def test_poses_labels_files_and_scenes(bag, tmp_path):
    path, stamps = bag
    res = extract([path], tmp_path / "ex", **QUIET)
    ex = Extract(tmp_path / "ex")
    assert res.num_frames == len(ex) == 48
    assert [f.stamp_ns for f in ex.frames] == stamps
    for f in ex.frames:  # translation linear in t and constant yaw rate: interpolation is exact
        np.testing.assert_allclose(f.T_odom_cam, T_odom_base(f.stamp_ns / 1e9) @ T_BASE_CAM, atol=1e-9)
    np.testing.assert_allclose(ex.T_base_cam, T_BASE_CAM, atol=1e-12)
    np.testing.assert_allclose(ex.K, K)
    assert ex.image_wh == WH
    assert np.array_equal(ex.rgb(3), image_of(3))
    assert np.array_equal(ex.fv_semantic(4), labels_of(4))
    assert ex.fv_semantic(3) is None and not ex.frames[3].labelled  # unlabelled frames are kept
    assert ex.depth_gt(5)[0, 0] == pytest.approx(5.005, abs=1e-3)
    # the 3 s gap after frame 23 starts scene 1; windows never cross it
    assert [f.scene for f in ex.frames] == [0] * 24 + [1] * 24
    for w in ex.windows:
        assert len({ex.frames[i].scene for i in (w.t0,) + w.implicit + w.pseudolabel}) == 1
    assert ex.manifest["num_labelled"] == 24
    # 12 labelled frames per scene (every other frame); offsets count labelled frames
    assert [w.t0 for w in ex.implicit_windows()] == [0, 2, 24, 26]
    assert ex.implicit_windows()[0].implicit == (0, 4, 8, 12, 16, 20)


def test_size_every_and_rerun_is_up_to_date(bag, tmp_path):
    path, stamps = bag
    cfg = ExtractConfig(size_wh=(16, 8), every=2)
    extract([path], tmp_path / "ex", config=cfg, **QUIET)
    ex = Extract(tmp_path / "ex")
    assert len(ex) == 24 and ex.rgb(0).shape == (8, 16, 3) and ex.fv_semantic(0).shape == (8, 16)
    np.testing.assert_allclose(ex.K[0], [20.0, 0.0, 7.5])  # pixel-centre aware resize of cx = 15.5
    again = extract([path], tmp_path / "ex", config=cfg, **QUIET)
    assert again.up_to_date
    with pytest.raises(InputError, match="already exists"):
        extract([path], tmp_path / "ex", **QUIET)  # other options, same out


def test_label_tolerance(tmp_path):
    path, _ = make_bag(tmp_path / "b", n=6, label_offset_ms={2: 3})
    extract([path], tmp_path / "exact", **QUIET)
    assert [f.labelled for f in Extract(tmp_path / "exact").frames] == [True, True, False, True, True, True]
    extract([path], tmp_path / "tol", config=ExtractConfig(label_tolerance_ms=5), **QUIET)
    assert all(f.labelled for f in Extract(tmp_path / "tol").frames)


def test_dropped_frames_are_counted(tmp_path):
    # odometry starts after the first two images and one message has a non-unit quaternion;
    # one image stamp is duplicated
    path, stamps = make_bag(tmp_path / "b", n=10, odom_start_ms=1150, bad_quat_ms=1410, duplicate=5)
    lines = []
    res = extract([path], tmp_path / "ex", progress=False, log=lines.append)
    ex = Extract(tmp_path / "ex")
    assert [f.stamp_ns for f in ex.frames] == stamps[2:]
    text = "\n".join(lines)
    assert "2 images dropped: odometry does not cover the image stamp" in text
    assert "1 images with a duplicate stamp" in text
    assert "non-unit" in text or "norm" in text
    assert res.summary.dropped_frames() == 3
    assert ex.manifest["summary"]["counts"]


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(with_odom=False), r"role odometry.*topics present: .*/camera/image_raw"),
        (dict(with_labels=False), r"role fv_semantic.*topics present"),
        (dict(k_change_at=3), r"camera_info changes mid-bag"),
    ],
)
def test_bad_bags_give_one_line_errors(tmp_path, kwargs, match):
    path, _ = make_bag(tmp_path / "b", n=6, **kwargs)
    with pytest.raises(InputError, match=match) as e:
        extract([path], tmp_path / "ex", **QUIET)
    assert "\n" not in str(e.value)
    assert not (tmp_path / "ex").exists()


def test_intrinsics_change_allowed_stores_per_frame_K(tmp_path):
    path, _ = make_bag(tmp_path / "b", n=6, k_change_at=3)
    extract([path], tmp_path / "ex", config=ExtractConfig(allow_intrinsics_change=True), **QUIET)
    ex = Extract(tmp_path / "ex")
    assert ex.K_of(0)[0, 0] == 40.0 and ex.K_of(4)[0, 0] == 41.0


def test_two_bags_are_two_scenes(tmp_path):
    a, _ = make_bag(tmp_path / "a", n=5)
    b, _ = make_bag(tmp_path / "b", n=5, t0_ms=1500)
    extract([a, b], tmp_path / "ex", **QUIET)
    ex = Extract(tmp_path / "ex")
    assert [f.scene for f in ex.frames] == [0] * 5 + [1] * 5 and [f.bag for f in ex.frames] == [0] * 5 + [1] * 5


def test_truncated_bag_keeps_frames_before_the_damage(tmp_path, monkeypatch):
    import xt_bagmaker as bagmaker

    monkeypatch.setattr(bagmaker, "WH", (96, 48))  # big frames: several 1 MB chunks
    path, stamps = make_bag(tmp_path / "b", n=80, with_depth=True)
    mcap = next(path.glob("*.mcap"))
    with open(mcap, "r+b") as f:
        f.truncate(int(mcap.stat().st_size * 0.6))
    lines = []
    res = extract([path], tmp_path / "ex", progress=False, log=lines.append)
    ex = Extract(tmp_path / "ex")
    assert 10 < len(ex) < 80
    assert [f.stamp_ns for f in ex.frames] == stamps[: len(ex)]
    assert any("DAMAGED" in line for line in lines) and res.summary.notes


def test_corrupt_chunk_mid_bag_keeps_frames_before_it(tmp_path, monkeypatch):
    import xt_bagmaker as bagmaker

    monkeypatch.setattr(bagmaker, "WH", (96, 48))
    path, stamps = make_bag(tmp_path / "b", n=80)
    mcap = next(path.glob("*.mcap"))
    data = bytearray(mcap.read_bytes())
    # the second chunk record (opcode 0x06): zero its zstd frame header, footer and index stay intact
    pos, chunks = 8, []
    while pos < len(data) and len(chunks) < 2:
        op, length = data[pos], int.from_bytes(data[pos + 1: pos + 9], "little")
        if op == 0x06:
            chunks.append(pos)
        pos += 9 + length
    body = chunks[1] + 9 + 28  # start/end time, sizes, crc
    body += 4 + int.from_bytes(data[body: body + 4], "little") + 8  # compression string, compressed size
    data[body: body + 64] = bytes(64)
    mcap.write_bytes(bytes(data))
    lines = []
    extract([path], tmp_path / "ex", progress=False, log=lines.append)
    ex = Extract(tmp_path / "ex")
    assert 5 < len(ex) < 80 and [f.stamp_ns for f in ex.frames] == stamps[: len(ex)]
    assert any("DAMAGED" in line for line in lines)


def test_full_disk_leaves_no_extract_and_resume_completes(bag, tmp_path, monkeypatch):
    import skyeye_core.data.files as files

    path, _ = bag
    real = files.atomic_write_bytes
    calls = {"n": 0}

    def flaky(p, data):
        calls["n"] += 1
        if calls["n"] == 20:
            raise OSError(errno.ENOSPC, "No space left on device")
        real(p, data)

    monkeypatch.setattr(files, "atomic_write_bytes", flaky)
    with pytest.raises(OSError, match="No space"):
        extract([path], tmp_path / "ex", **QUIET)
    assert not (tmp_path / "ex").exists() and (tmp_path / "ex.partial").is_dir()
    assert not list((tmp_path / "ex.partial").rglob("*.tmp"))
    monkeypatch.setattr(files, "atomic_write_bytes", real)
    res = extract([path], tmp_path / "ex", **QUIET)
    assert 0 < res.num_written < 48 + 24 + 48  # files written before the failure were kept, not redone
    extract([path], tmp_path / "ref", **QUIET)
    for kind in ("rgb", "fv_semantic", "depth_gt"):
        for f in sorted((tmp_path / "ref" / kind).iterdir()):
            assert (tmp_path / "ex" / kind / f.name).read_bytes() == f.read_bytes()
    assert (tmp_path / "ex" / "frames.jsonl").read_text() == (tmp_path / "ref" / "frames.jsonl").read_text()


def test_shards_merge_into_the_same_extract_as_one_run(bag, tmp_path):
    path, _ = bag
    extract([path], tmp_path / "one", **QUIET)
    for i in range(3):
        extract([path], tmp_path / "many", shard=(i, 3), **QUIET)
    with pytest.raises(InputError, match="shard"):
        Extract(tmp_path / "many.shard-0-of-3")
    assert cli_main(["extract", "--merge", "--out", str(tmp_path / "many")]) == 0
    one, many = tmp_path / "one", tmp_path / "many"
    names = sorted(p.relative_to(one) for p in one.rglob("*") if p.is_file())
    assert names == sorted(p.relative_to(many) for p in many.rglob("*") if p.is_file())
    for n in names:
        assert (one / n).read_bytes() == (many / n).read_bytes(), n


def test_cli_extract_and_errors(bag, tmp_path, capsys):
    path, _ = bag
    assert cli_main(["extract", str(path), "--out", str(tmp_path / "ex"), "--no-progress", "--size", "16x8"]) == 0
    assert json.loads((tmp_path / "ex" / "manifest.json").read_text())["image_wh"] == [16, 8]
    capsys.readouterr()
    assert cli_main(["extract", str(tmp_path / "nope"), "--out", str(tmp_path / "x"), "--no-progress"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("skyeye extract: error:") and "nope" in err and "\n" not in err


def test_import_bag_and_extract_stay_free_of_rclpy():
    code = "import sys, skyeye_ros.bag, skyeye_ros.extract, skyeye_core.data; print('rclpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_cli_pseudolabel_window_is_what_windows_json_holds(tmp_path):
    path, _ = make_bag(tmp_path / "drive", n=20, label_every=1)
    assert cli_main(["extract", str(path), "--out", str(tmp_path / "ex"), "--pseudolabel-window", "2,10",
                     "--no-progress"]) == 0
    ex = Extract(tmp_path / "ex")
    assert (ex.window_config.pseudolabel_before, ex.window_config.pseudolabel_after) == (2, 10)
    assert all(f.labelled for f in ex.frames) and len(ex) == 20
    w = {w.t0: w for w in ex.windows}
    assert list(w[5].pseudolabel) == list(range(3, 16))  # exactly 2 before t0, t0, 10 after
    assert list(w[0].pseudolabel) == list(range(0, 11)) and list(w[15].pseudolabel) == list(range(13, 20))
