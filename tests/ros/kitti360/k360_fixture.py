"""Write a tiny KITTI-360 folder (the official layout, file names and text formats) from a simulated drive.

What it writes under ``root`` for sequence ``SEQ`` (frames 0..n-1 of the simulator, one 10 Hz drive):

* ``calibration/perspective.txt`` (calib_time, corner_dist, S/K/D/R/T of the raw cameras, S_rect/R_rect/P_rect
  of cameras 00 and 01) and ``calibration/calib_cam_to_pose.txt`` (image_00..image_03, 3x4 row-major);
* ``data_2d_raw/SEQ/image_00/data_rect/NNNNNNNNNN.png`` (RGB) and ``image_00/timestamps.txt`` (every frame);
* ``data_poses/SEQ/poses.txt`` (frame + 3x4 T_world_pose, only ``posed`` frames) and ``cam0_to_world.txt``
  (frame + 4x4 of the rectified camera 0);
* ``data_2d_semantics/train/SEQ/image_00/semantic/NNNNNNNNNN.png``: KITTI-360 label ids (``labelled`` frames);
* optionally a BEV release ``bev/bev_msk/bev_ortho/SEQ;NNNNNNNNNN.png`` + ``bev/metadata_ortho.bin``.

The world frame is z up, far from the origin and turned, like KITTI-360's; the pose frame is the OXTS frame
(x forward, y right, z down) 0.93 m above the road; R_rect_00 is a small rotation as in the real file. The
simulator's FV ids become KITTI-360 ids (building alternates building/wall/fence by column, two-wheeler
bicycle/rider, truck truck/bus), and a block of pole (17) and of 250 (no KITTI-360 id) sits in every label.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from skyeye_core.classes import FV_CLASSES, IGNORE_ID
from skyeye_core.datasets.kitti360 import kitti360_label_id
from skyeye_core.geometry import inv_T, make_T, rpy_to_R
from skyeye_core.sim import simulate_drive

SEQ = "2013_05_28_drive_0003_sync"
T_WORLD_SIMODOM = make_T(rpy_to_R(0.0, 0.0, 0.7), [3639.236961, 1708.205377, 122.056814])
T_SIMBASE_POSE = make_T(np.diag([1.0, -1.0, -1.0]), [0.05, 0.0, 0.93])  # OXTS frame above the road
R_RECT = rpy_to_R(0.0032, -0.0001, 0.0071)
FIRST_STAMP = "2013-05-28 08:46:02.802860288"
FIRST_STAMP_NS = 1369730762802860288  # the same instant as UTC nanoseconds
BLOCK_POLE = (slice(2, 6), slice(2, 8))  # rows, cols of the pole (17) block
BLOCK_ODD = (slice(2, 6), slice(10, 16))  # rows, cols of the 250 (not a KITTI-360 id) block

_K360_OF_FV = {"road": ["road"], "sidewalk": ["sidewalk"], "building": ["building", "wall", "fence"],
               "vegetation": ["vegetation"], "terrain": ["terrain"], "sky": ["sky"], "person": ["person"],
               "two_wheeler": ["bicycle", "rider"], "car": ["car"], "truck": ["truck", "bus"]}


@dataclass
class Fixture:
    root: Path
    seq: str
    size_wh: tuple[int, int]
    frames: list[int]
    posed: list[int]
    labelled: list[int]
    bev_frames: list[int]
    stamps_ns: list[int]
    rgb: dict = field(default_factory=dict)  # frame -> (H, W, 3) RGB written
    fv_expected: dict = field(default_factory=dict)  # frame -> (H, W) FV ids the converter must produce
    T_simodom_cam: dict = field(default_factory=dict)  # frame -> true camera pose in the sim odom frame
    bev_tensor: dict = field(default_factory=dict)  # frame -> (Z, X) BEV ids the release encodes
    twist_linear: dict = field(default_factory=dict)  # frame -> the simulator's body velocity (m/s)
    bev_dir: Path | None = None


def fv_to_kitti360(fv: np.ndarray) -> np.ndarray:
    """Simulator FV ids -> KITTI-360 label ids (alternating the merged labels by column); 255 -> unlabeled."""
    out = np.zeros(fv.shape, np.uint8)  # 0 = unlabeled
    cols = np.arange(fv.shape[1])[None, :].repeat(fv.shape[0], 0)
    for i, name in enumerate(FV_CLASSES):
        opts = [kitti360_label_id(n) for n in _K360_OF_FV[name]]
        m = fv == i
        out[m] = np.asarray(opts, np.uint8)[(cols[m] // 3) % len(opts)]
    return out


def _fmt(vals, spec="%.12e") -> str:
    return " ".join(spec % v for v in np.asarray(vals, dtype=np.float64).reshape(-1))


def write_perspective(path: Path, K: np.ndarray, wh: tuple[int, int]) -> None:
    P0 = np.c_[K, np.zeros(3)]
    P1 = P0.copy()
    P1[0, 3] = -0.6 * K[0, 0]  # 60 cm stereo baseline
    raw_K = np.array([[K[0, 0] * 1.43, 0, K[0, 2]], [0, K[1, 1] * 1.43, K[1, 2]], [0, 0, 1]])
    lines = ["calib_time: 09-Jan-2012 14:00:15", "corner_dist: 9.950000e-02"]
    for cam, T in (("00", [0.0, 0.0, 0.0]), ("01", [-0.59, 0.002, 0.0005])):
        lines += [f"S_{cam}: {_fmt([wh[0] * 0.99, wh[1] * 1.36], '%.6e')}", f"K_{cam}: {_fmt(raw_K, '%.6e')}",
                  f"D_{cam}: {_fmt([-0.344, 0.202, 0.0007, 0.0002, -0.072], '%.6e')}",
                  f"R_{cam}: {_fmt(np.eye(3), '%.6e')}", f"T_{cam}: {_fmt(T, '%.6e')}",
                  f"S_rect_{cam}: {_fmt(wh, '%.6e')}", f"R_rect_{cam}: {_fmt(R_RECT)}",
                  f"P_rect_{cam}: {_fmt(P0 if cam == '00' else P1)}"]
    path.write_text("\n".join(lines) + "\n")


def write_cam_to_pose(path: Path, T_pose_cam0: np.ndarray) -> None:
    rows = []
    for k in range(4):  # the other cameras sit beside camera 0 (not used by the converter)
        T = T_pose_cam0.copy()
        T[1, 3] += 0.6 * k
        rows.append(f"image_{k:02d}: " + " ".join(f"{v:.10f}" for v in T[:3].reshape(-1)))
    path.write_text("\n".join(rows) + "\n")


def stamp_text(ns: int) -> str:
    sec, frac = divmod(int(ns), 1_000_000_000)
    import datetime as _dt

    d = _dt.datetime.fromtimestamp(sec, tz=_dt.timezone.utc)
    return d.strftime("%Y-%m-%d %H:%M:%S") + f".{frac:09d}"


def _mp(obj) -> bytes:
    """A MessagePack encoder for the fixture's metadata (dict, list, str, small ints, None)."""
    if obj is None:
        return b"\xc0"
    if isinstance(obj, bool):
        return b"\xc3" if obj else b"\xc2"
    if isinstance(obj, int):
        if 0 <= obj < 128:
            return bytes([obj])
        if 0 <= obj < 1 << 16:
            return b"\xcd" + struct.pack(">H", obj)
        return b"\xd3" + struct.pack(">q", obj)
    if isinstance(obj, float):
        return b"\xcb" + struct.pack(">d", obj)
    if isinstance(obj, str):
        b = obj.encode()
        return (bytes([0xA0 | len(b)]) if len(b) < 32 else b"\xd9" + bytes([len(b)])) + b
    if isinstance(obj, (list, tuple)):
        head = bytes([0x90 | len(obj)]) if len(obj) < 16 else b"\xdc" + struct.pack(">H", len(obj))
        return head + b"".join(_mp(v) for v in obj)
    if isinstance(obj, dict):
        head = bytes([0x80 | len(obj)]) if len(obj) < 16 else b"\xde" + struct.pack(">H", len(obj))
        return head + b"".join(_mp(k) + _mp(v) for k, v in obj.items())
    raise TypeError(type(obj))


BEV_CATEGORY_NAMES = ["road", "sidewalk", "building", "terrain", "person", "2-wheeler", "car", "truck"]


def bev_pattern() -> tuple[np.ndarray, list[int], np.ndarray]:
    """An asymmetric sideways segment mask, its ``cat`` list and the BEV tensor it encodes.

    Segments: 0 void, 1 road (near half, centre), 2 car (left & far), 3 truck (right & near), 4 building
    (one row at the far left corner).
    """
    side = np.zeros((768, 704), np.uint16)
    side[300:460, 0:350] = 1  # road: lateral centre, near half
    side[0:100, 600:704] = 2  # car: left (rows 0..99) and far (columns 600..703)
    side[700:768, 0:50] = 3  # truck: right and near
    side[0, 650:704] = 4  # building: the leftmost row, far
    cat = [255, 0, 6, 7, 2]
    lut = np.array(cat, np.uint8)
    return side, cat, lut[side].T.copy()


def write_fixture(root: Path, num_frames: int = 10, size_wh=(352, 96), posed=(1, 2, 3, 5, 6, 8),
                  labelled=(0, 2, 3, 4, 5, 6, 8, 9), bev_frames=(3, 5), seed: int = 3, pitch_deg: float = 1.0,
                  noise: float = 0.0, repeat_to: int | None = None) -> Fixture:
    """Write the folder; ``repeat_to`` renders ``num_frames`` and reuses them cyclically up to that many frames."""
    root = Path(root)
    n_out = repeat_to or num_frames
    drive = simulate_drive(seed, num_frames, size_wh, pitch_deg=pitch_deg)
    W, H = drive.image_wh
    T_simbase_rect = drive.T_base_cam
    T_pose_rect = inv_T(T_SIMBASE_POSE) @ T_simbase_rect
    T_pose_cam = T_pose_rect @ make_T(R_RECT, np.zeros(3))  # so that T_pose_cam @ inv(R_rect) = T_pose_rect
    cal = root / "calibration"
    raw = root / "data_2d_raw" / SEQ / "image_00"
    sem = root / "data_2d_semantics" / "train" / SEQ / "image_00" / "semantic"
    pose_dir = root / "data_poses" / SEQ
    for d in (cal, raw / "data_rect", sem, pose_dir):
        d.mkdir(parents=True, exist_ok=True)
    write_perspective(cal / "perspective.txt", drive.K, (W, H))
    write_cam_to_pose(cal / "calib_cam_to_pose.txt", T_pose_cam)
    fx = Fixture(root, SEQ, (W, H), list(range(n_out)), [p for p in posed if p < n_out],
                 [f for f in labelled if f < n_out], [f for f in bev_frames if f < n_out], [])
    rng = np.random.default_rng(0)
    rendered = [drive.render(k) for k in range(num_frames)]
    pose_lines, cam_lines, stamp_lines = [], [], []
    for f in range(n_out):
        fr = rendered[f % num_frames]
        stamp = FIRST_STAMP_NS + f * 100_000_000 + (f * 37 % 11) * 1000  # 10 Hz, a few microseconds of jitter
        fx.stamps_ns.append(stamp)
        stamp_lines.append(stamp_text(stamp))
        rgb = fr.rgb
        if noise > 0:
            rgb = np.clip(rgb + rng.normal(0, noise, rgb.shape), 0, 255).astype(np.uint8)
        cv2.imwrite(str(raw / "data_rect" / f"{f:010d}.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        if repeat_to is None:
            fx.rgb[f] = rgb
            fx.T_simodom_cam[f] = fr.T_odom_base @ T_simbase_rect
            fx.twist_linear[f] = np.asarray(fr.twist_linear, dtype=np.float64)
        T_world_pose = T_WORLD_SIMODOM @ fr.T_odom_base @ T_SIMBASE_POSE
        if f in posed:
            pose_lines.append(f"{f} " + " ".join(f"{v:.10f}" for v in T_world_pose[:3].reshape(-1)))
            cam_lines.append(f"{f} " + " ".join(f"{v:.10f}" for v in (T_world_pose @ T_pose_rect).reshape(-1)))
        if f in labelled:
            ids = fv_to_kitti360(fr.fv_labels)
            ids[BLOCK_POLE] = kitti360_label_id("pole")
            ids[BLOCK_ODD] = 250
            cv2.imwrite(str(sem / f"{f:010d}.png"), ids)
            exp = fr.fv_labels.copy()
            exp[BLOCK_POLE] = IGNORE_ID
            exp[BLOCK_ODD] = IGNORE_ID
            fx.fv_expected[f] = exp
    (raw / "timestamps.txt").write_text("\n".join(stamp_lines) + "\n")
    (pose_dir / "poses.txt").write_text("\n".join(pose_lines) + "\n")
    (pose_dir / "cam0_to_world.txt").write_text("\n".join(cam_lines) + "\n")
    if fx.bev_frames:
        bev_root = root / "bev"
        msk = bev_root / "bev_msk" / "bev_ortho"
        msk.mkdir(parents=True, exist_ok=True)
        side, cat, tensor = bev_pattern()
        images = []
        for f in fx.bev_frames:
            cv2.imwrite(str(msk / f"{SEQ};{f:010d}.png"), side)
            images.append({"id": f"{SEQ};{f:010d}", "cat": cat, "iscrowd": [0] * len(cat), "size": [768, 704]})
            fx.bev_tensor[f] = tensor
        meta = {"meta": {"categories": BEV_CATEGORY_NAMES, "num_stuff": 4, "original_ids": list(range(8))},
                "images": images}
        (bev_root / "metadata_ortho.bin").write_bytes(_mp(meta))
        fx.bev_dir = bev_root
    return fx
