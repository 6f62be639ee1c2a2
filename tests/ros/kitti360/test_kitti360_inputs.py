"""Bad KITTI-360 input gets one clear error and leaves nothing behind; label map, time, MessagePack known answers."""

import shutil
import struct

import cv2
import numpy as np
import pytest
from k360_fixture import FIRST_STAMP, FIRST_STAMP_NS, SEQ, _mp, write_fixture

from skyeye_core.classes import fv_id
from skyeye_core.datasets.kitti360 import KITTI360_TO_FV, bev_id_of_category, kitti360_to_fv
from skyeye_core.errors import InputError
from skyeye_ros.cli import main
from skyeye_ros.kitti360 import kitti360_to_bag, parse_frame_range
from skyeye_ros.kitti360.bev import BevRelease, tensor_to_sideways
from skyeye_ros.kitti360.msgpack_read import unpackb
from skyeye_ros.kitti360.poses import read_timestamps

NOLOG = {"log": lambda *a: None}


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    return write_fixture(tmp_path_factory.mktemp("k360in") / "KITTI-360", num_frames=4, posed=(0, 1, 3),
                         labelled=(1, 2), bev_frames=()).root


@pytest.fixture
def root(base, tmp_path):
    return shutil.copytree(base, tmp_path / "KITTI-360")


def _fails(root, match, out=None, **kw):
    out = out or root.parent / "bag"
    with pytest.raises(InputError, match=match) as ei:
        kitti360_to_bag(root, kw.pop("seq", SEQ), out, **kw, **NOLOG)
    assert "\n" not in str(ei.value)
    assert not out.exists()
    assert not [p for p in out.parent.iterdir() if ".partial" in p.name]  # nothing half-written
    return str(ei.value)


def test_missing_calibration_file(root):
    (root / "calibration" / "calib_cam_to_pose.txt").unlink()
    msg = _fails(root, "calib_cam_to_pose.txt: calibration file missing")
    assert "KITTI-360 calibration" in msg


def test_missing_calibration_key(root):
    p = root / "calibration" / "perspective.txt"
    p.write_text("\n".join(ln for ln in p.read_text().splitlines() if not ln.startswith("P_rect_00")))
    _fails(root, r"perspective.txt: no P_rect_00 line")


def test_unknown_sequence_lists_the_ones_found(root):
    msg = _fails(root, "sequence '2013_05_28_drive_0099_sync' not found", seq="2013_05_28_drive_0099_sync")
    assert SEQ in msg


def test_malformed_poses_line_names_file_and_line(root):
    p = root / "data_poses" / SEQ / "poses.txt"
    lines = p.read_text().splitlines()
    lines[1] = " ".join(lines[1].split()[:-1])  # 12 fields instead of 13
    p.write_text("\n".join(lines) + "\n")
    _fails(root, r"poses.txt line 2: 12 fields; expected a frame index and 12 numbers")
    lines[1] = lines[1] + " abc"
    p.write_text("\n".join(lines) + "\n")
    _fails(root, r"poses.txt line 2: .* is not a frame index and 12 numbers")


def test_malformed_timestamp_line(root):
    p = root / "data_2d_raw" / SEQ / "image_00" / "timestamps.txt"
    lines = p.read_text().splitlines()
    lines[2] = "28.05.2013 08:46:03"
    p.write_text("\n".join(lines) + "\n")
    _fails(root, r"timestamps.txt line 3: .*expected 'YYYY-MM-DD HH:MM:SS.fffffffff'")


def test_images_of_inconsistent_size(root):
    img = root / "data_2d_raw" / SEQ / "image_00" / "data_rect" / "0000000001.png"
    cv2.imwrite(str(img), np.zeros((96, 350, 3), np.uint8))
    _fails(root, r"0000000001.png: image is 350x96; expected 352x96 .*inconsistent size")
    lab = root / "data_2d_semantics" / "train" / SEQ / "image_00" / "semantic" / "0000000002.png"
    cv2.imwrite(str(img), np.zeros((96, 352, 3), np.uint8))  # the image is fine again, a label is not
    cv2.imwrite(str(lab), np.zeros((48, 352), np.uint8))
    _fails(root, r"0000000002.png: semantic label is 352x48; expected 352x96")


def test_undecodable_image_mid_stream_leaves_nothing(root):
    img = root / "data_2d_raw" / SEQ / "image_00" / "data_rect" / "0000000003.png"
    img.write_bytes(img.read_bytes()[:60])  # a valid header, no pixels: found only when decoding
    _fails(root, r"0000000003.png: cannot be decoded")


def test_existing_output(root):
    out = root.parent / "bag"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    with pytest.raises(InputError, match="output exists already; pass --overwrite"):
        kitti360_to_bag(root, SEQ, out, **NOLOG)
    assert (out / "keep.txt").is_file()
    s = kitti360_to_bag(root, SEQ, out, overwrite=True, **NOLOG)
    assert s["written"] == 4 and not (out / "keep.txt").exists() and (out / "metadata.yaml").is_file()


def test_cross_check_warns_beyond_one_millimetre(root):
    p = root / "data_poses" / SEQ / "cam0_to_world.txt"
    lines = p.read_text().splitlines()
    v = lines[1].split()
    v[4] = f"{float(v[4]) + 0.005:.10f}"  # x translation of frame 1 moved by 5 mm
    lines[1] = " ".join(v)
    p.write_text("\n".join(lines) + "\n")
    logs = []
    s = kitti360_to_bag(root, SEQ, root.parent / "bag", log=logs.append)
    assert s["cross_check"]["max_translation_m"] == pytest.approx(0.005, abs=1e-6)
    assert any(m.startswith("warning:") and "frame 1" in m and "5.00 mm" in m for m in logs)


def test_cli_prints_one_line_errors_and_json(root, capsys):
    assert main(["kitti360-to-bag", str(root), "--sequence", "nope", "--out", str(root.parent / "b"), "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("skyeye kitti360-to-bag: error: sequence 'nope' not found")
    assert main(["kitti360-to-bag", str(root), "--sequence", SEQ, "--out", str(root.parent / "b"), "--quiet",
                 "--size", "176x48", "--compressed"]) == 0
    assert '"written": 4' in capsys.readouterr().out


def test_frame_range_parsing():
    assert parse_frame_range("3:7") == (3, 7) and parse_frame_range(":5") == (None, 5)
    assert parse_frame_range("250:") == (250, None) and parse_frame_range(None) == (None, None)
    for bad in ("7:3", "a:b", "5", "-1:4"):
        with pytest.raises(InputError, match="--frames"):
            parse_frame_range(bad)


def test_label_map_known_answers():
    want = {7: "road", 8: "sidewalk", 11: "building", 12: "building", 13: "building", 34: "building",
            35: "building", 21: "vegetation", 22: "terrain", 23: "sky", 24: "person", 25: "two_wheeler",
            32: "two_wheeler", 33: "two_wheeler", 26: "car", 27: "truck", 28: "truck"}
    for i in range(256):
        assert KITTI360_TO_FV[i] == (fv_id(want[i]) if i in want else 255), i
    # parking, rail track, guard rail, pole, traffic sign, caravan, trailer, train, unknown *: ignored
    assert set(kitti360_to_fv(np.array([9, 10, 14, 17, 20, 29, 30, 31, 42, 43, 44, 45, 250]))) == {255}
    with pytest.raises(ValueError, match="0..255"):
        kitti360_to_fv(np.array([7, 300], np.uint16))


def test_timestamps_are_utc_nanoseconds(tmp_path):
    p = tmp_path / "timestamps.txt"
    p.write_text(f"{FIRST_STAMP}\n2013-05-28 08:46:02.9\n")
    t = read_timestamps(p)
    assert t[0] == FIRST_STAMP_NS == 1369730762 * 10**9 + 802860288  # date -u -d @1369730762: 08:46:02 UTC
    assert t[1] == 1369730762 * 10**9 + 900_000_000


def test_messagepack_reader_known_answers():
    doc = {"meta": {"categories": ["road", "car"], "x": -3, "f": 0.5, "big": 70000, "neg": -200},
           "images": [{"id": "a" * 40, "cat": list(range(20))}], "none": None, "t": True}
    assert unpackb(_mp(doc)) == doc
    raw = b"\xcb" + struct.pack(">d", 1.25) + b"\xd0\x80"  # float64 then int8 -128
    assert unpackb(raw[:9]) == 1.25 and unpackb(raw[9:]) == -128
    with pytest.raises(InputError, match="ends early"):
        unpackb(_mp(doc)[:-3], "metadata_ortho.bin")


def test_bev_release_without_metadata_uses_png_values_as_bev_ids(tmp_path):
    d = tmp_path / "bev_msk" / "bev_ortho"
    d.mkdir(parents=True)
    tensor = np.full((704, 768), 255, np.uint8)
    tensor[:10, :20] = 6  # car near-left
    tensor[100, 100] = 9  # not a BEV id
    cv2.imwrite(str(d / f"{SEQ};0000000042.png"), tensor_to_sideways(tensor))
    rel = BevRelease(tmp_path, SEQ)
    assert rel.has(42) and not rel.has(41) and rel.meta_path is None
    got = rel.tensor(42)
    assert got[5, 5] == 6 and got[100, 100] == 255 and got.shape == (704, 768)
    assert np.array_equal(BevRelease(d, SEQ).tensor(42), got)  # the bev_ortho folder itself works too
    assert bev_id_of_category("2-wheeler") == 5 and bev_id_of_category("vegetation") == 255


def test_bev_release_checks_before_writing(tmp_path):
    fx = write_fixture(tmp_path / "K", num_frames=3, posed=(0, 1, 2), labelled=(), bev_frames=(1,))
    meta = fx.bev_dir / "metadata_ortho.bin"
    meta.write_bytes(_mp({"meta": {"categories": ["road"]}, "images": []}))  # no entry for the mask
    with pytest.raises(InputError, match=r"metadata_ortho.bin: no entry for image .*;0000000001"):
        kitti360_to_bag(fx.root, SEQ, tmp_path / "b", bev_gt=fx.bev_dir, **NOLOG)
    assert not (tmp_path / "b").exists()
    meta.unlink()
    cv2.imwrite(str(next((fx.bev_dir / "bev_msk" / "bev_ortho").iterdir())), np.zeros((704, 768), np.uint8))
    with pytest.raises(InputError, match="704 rows x 768 columns; expected the sideways layout 768 x 704"):
        kitti360_to_bag(fx.root, SEQ, tmp_path / "b", bev_gt=fx.bev_dir, **NOLOG)
