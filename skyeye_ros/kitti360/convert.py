"""``kitti360_to_bag``: one KITTI-360 sequence -> a rosbag2 bag with the SkyEye topics (docs/kitti360.md).

Topics (names from ``msg_configs/kitti360.yaml``), every message of frame k stamped with line k of
``timestamps.txt`` (read as UTC):

* ``image`` (rgb8) or ``image_compressed`` (jpeg, ``compressed``): the rectified image_00, resized to ``size_wh``.
* ``camera_info``: K = P_rect_00[:, :3] scaled to ``size_wh`` (P = [K | 0], rectified: no distortion).
* ``extrinsics``: /tf_static base_link -> the rectified camera's optical frame, once at the first stamp.
* ``odometry``: base_link in odom (the world moved to the first written frame); twist by central differences.
* ``fv_semantic``: mono8 FV ids of the frames with a KITTI-360 semantic PNG (skyeye_core.datasets.kitti360).
* ``bev_gt`` (``bev_gt`` folder given): the release's BEV mask in the DESIGN.md section 4 OccupancyGrid encoding.

Frames are decoded and encoded by a small thread pool with a bounded number in flight and written in
order, so memory does not depend on the sequence length. Everything is checked (calibration, poses,
timestamps, image sizes from the PNG headers) before the first byte is written; the bag is built in a
temporary sibling and renamed into place only when complete (skyeye_ros.bag.BagWriter).
"""

from __future__ import annotations

import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from skyeye_core.datasets.kitti360 import kitti360_to_fv
from skyeye_core.errors import InputError
from skyeye_core.geometry import PAPER_GRID, inv_T, resize_intrinsics
from skyeye_core.progress import progress as progress_bar

from .bev import BevRelease
from .calib import DEFAULT_CAMERA_HEIGHT_M, make_rig, read_cam_to_pose, read_perspective
from .layout import list_frames, open_sequence, png_header
from .poses import (
    INTERPOLATED,
    NO_POSE,
    OUTSIDE,
    POSED,
    assign_poses,
    odom_origin,
    read_cam0_to_world,
    read_poses,
    read_timestamps,
    twists_from_poses,
    world_to_odom,
)

__all__ = ["kitti360_to_bag", "parse_frame_range", "default_kitti360_topics", "CROSS_CHECK_TOL_M"]

CROSS_CHECK_TOL_M = 1e-3  # poses.txt chain vs cam0_to_world.txt: warn beyond 1 mm
_IN_FLIGHT = 8  # frames decoded ahead of the writer


def parse_frame_range(text: str | None) -> tuple[int | None, int | None]:
    """``"a:b"`` -> (a, b) frame indices, a inclusive, b exclusive; either may be empty; None -> all."""
    if text is None or str(text).strip() in ("", ":"):
        return None, None
    a, sep, b = str(text).partition(":")
    try:
        lo = int(a) if a.strip() else None
        hi = int(b) if b.strip() else None
    except ValueError:
        lo = hi = -1
    if not sep or (lo is not None and lo < 0) or (hi is not None and hi < 0) or (lo is not None and hi is not None and hi <= lo):
        raise InputError(f"--frames {text!r}: expected a:b frame indices with 0 <= a < b (either may be left out)")
    return lo, hi


def default_kitti360_topics() -> Path:
    """``msg_configs/kitti360.yaml`` of the source tree, else of the installed share dir."""
    import sys

    for c in (Path(__file__).resolve().parents[2] / "msg_configs" / "kitti360.yaml",
              Path(sys.prefix) / "share" / "skyeye_ros" / "msg_configs" / "kitti360.yaml"):
        if c.is_file():
            return c
    raise InputError("msg_configs/kitti360.yaml not found; pass --topics YAML")


def _check_sizes(paths, want_wh, what: str, colour: bool) -> None:
    for p in paths:
        w, h, depth, ctype = png_header(p)
        if (w, h) != tuple(want_wh):
            raise InputError(f"{p}: {what} is {w}x{h}; expected {want_wh[0]}x{want_wh[1]} (S_rect_00 of "
                             "calibration/perspective.txt): images of inconsistent size")
        if colour and (depth != 8 or ctype not in (2, 6)):
            raise InputError(f"{p}: PNG bit depth {depth}, colour type {ctype}; expected an 8-bit RGB image")
        if not colour and (depth != 8 or ctype != 0):
            raise InputError(f"{p}: PNG bit depth {depth}, colour type {ctype}; expected 8-bit grey KITTI-360 label ids")


def _cross_check(seq, rig, frames, T_world_pose_of: dict, log) -> dict:
    if not seq.cam0_to_world.is_file():
        log(f"note: {seq.cam0_to_world} missing; the camera chain is not cross-checked")
        return {"frames": 0, "max_translation_m": None, "max_rotation_deg": None}
    cf, cT = read_cam0_to_world(seq.cam0_to_world)
    worst_t, worst_r, n, worst_f = 0.0, 0.0, 0, None
    wanted = set(int(f) for f in frames)
    for f, T_file in zip(cf, cT):
        if int(f) not in wanted or int(f) not in T_world_pose_of:
            continue
        D = inv_T(T_file) @ (T_world_pose_of[int(f)] @ rig.T_pose_rect)
        dt = float(np.linalg.norm(D[:3, 3]))
        dr = float(np.degrees(np.arccos(np.clip((np.trace(D[:3, :3]) - 1) / 2, -1, 1))))
        if dt > worst_t:
            worst_t, worst_f = dt, int(f)
        worst_r = max(worst_r, dr)
        n += 1
    if worst_t > CROSS_CHECK_TOL_M:
        log(f"warning: {seq.cam0_to_world}: frame {worst_f} differs from poses.txt @ calib_cam_to_pose @ inv(R_rect_00) "
            f"by {worst_t * 1000:.2f} mm (rotation up to {worst_r:.4f} deg); expected agreement within 1 mm")
    return {"frames": n, "max_translation_m": worst_t, "max_rotation_deg": worst_r}


def _encode_frame(job, ctx):
    """Worker: decode, resize, map and serialise one frame -> list of (topic, msgtype, raw CDR)."""
    import cv2

    from skyeye_ros.bag import messages as M
    from skyeye_ros.bag import typestore
    from skyeye_ros.convert import bev_to_occupancy_fields

    f, stamp, T_odom_base, (v_lin, v_ang), img_path, lab_path, has_bev = job
    tm, W, H, src_wh = ctx["tm"], ctx["W"], ctx["H"], ctx["src_wh"]
    cam, ts = tm.camera_frame, typestore()
    out = []
    bgr = cv2.imread(str(img_path), cv2.IMREAD_COLOR)
    if bgr is None or bgr.shape[1::-1] != tuple(src_wh):
        raise InputError(f"{img_path}: cannot be decoded as a {src_wh[0]}x{src_wh[1]} RGB image")
    if (W, H) != tuple(src_wh):
        bgr = cv2.resize(bgr, (W, H), interpolation=cv2.INTER_AREA if W < src_wh[0] else cv2.INTER_LINEAR)
    rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    out.append((tm.camera_info, M.MSGTYPE_CAMERA_INFO, M.camera_info_msg(ctx["K"], W, H, stamp, cam)))
    if ctx["compressed"]:
        out.append((tm.image_compressed, M.MSGTYPE_COMPRESSED_IMAGE,
                    M.compressed_image_msg(rgb, stamp, cam, "jpeg", ctx["jpeg_quality"])))
    else:
        out.append((tm.image, M.MSGTYPE_IMAGE, M.image_msg(rgb, "rgb8", stamp, cam)))
    if lab_path is not None:
        ids = cv2.imread(str(lab_path), cv2.IMREAD_UNCHANGED)
        if ids is None or ids.ndim != 2 or ids.shape[::-1] != tuple(src_wh):
            raise InputError(f"{lab_path}: cannot be decoded as a {src_wh[0]}x{src_wh[1]} label-id PNG")
        fv = kitti360_to_fv(ids)
        if (W, H) != tuple(src_wh):
            fv = cv2.resize(fv, (W, H), interpolation=cv2.INTER_NEAREST)
        out.append((tm.fv_semantic, M.MSGTYPE_IMAGE, M.image_msg(fv, "mono8", stamp, cam)))
    out.append((tm.odometry, M.MSGTYPE_ODOMETRY, M.odometry_msg(T_odom_base, stamp, "odom", tm.base_frame, v_lin, v_ang)))
    if has_bev:
        fields = bev_to_occupancy_fields(ctx["bev"].tensor(f), PAPER_GRID, None, ctx["camera_height_m"])
        out.append((tm.bev_gt, M.MSGTYPE_OCCUPANCY_GRID, M.occupancy_grid_msg(fields, stamp, cam)))
    return [(topic, mt, ts.serialize_cdr(msg, mt)) for topic, mt, msg in out]


def kitti360_to_bag(root: str | Path, sequence: str, out: str | Path, frames: str | tuple | None = None,
                    size_wh: tuple[int, int] | None = None, compressed: bool = False, interpolate: bool = True,
                    bev_gt: str | Path | None = None, overwrite: bool = False,
                    camera_height_m: float = DEFAULT_CAMERA_HEIGHT_M, jpeg_quality: int = 90,
                    topics: str | Path | None = None, workers: int = 2, progress: bool = False, log=print) -> dict:
    """Convert ``sequence`` of the KITTI-360 folder ``root`` into the bag ``out``; returns a summary dict.

    Args:
        frames: ``"a:b"`` or ``(a, b)``: image frames a (inclusive) to b (exclusive); None = all.
        size_wh: output image size (W, H); None keeps S_rect_00 (1408x376).
        compressed: jpeg CompressedImage instead of rgb8 Image.
        interpolate: SLERP-interpolate frames without a pose line (False: drop them).
        bev_gt: KITTI-360 BEV release folder (bev_msk/bev_ortho/) to write ``/bev/ground_truth`` from.
        camera_height_m: camera height above the road; places base_link on the ground.
        topics: topic map YAML (default ``msg_configs/kitti360.yaml``).
        workers: decoding/encoding threads.
    Raises:
        InputError: missing/malformed calibration, poses or timestamps, unknown sequence, inconsistent
            image sizes, an existing output without ``overwrite``.
    """
    from skyeye_ros.bag import BagWriter, load_topic_map
    from skyeye_ros.bag import messages as M

    t_start = time.perf_counter()
    out = Path(out)
    if out.exists() and not overwrite:
        raise InputError(f"{out}: output exists already; pass --overwrite to replace it")
    if not out.parent.is_dir():
        raise InputError(f"{out}: parent directory {out.parent} does not exist")
    if not 1 <= int(jpeg_quality) <= 100:
        raise InputError(f"--jpeg-quality {jpeg_quality}: expected 1..100")
    tm = load_topic_map(topics if topics is not None else default_kitti360_topics())
    needed = [("image_compressed" if compressed else "image"), "camera_info", "extrinsics", "odometry", "fv_semantic"]
    if bev_gt is not None:
        needed.append("bev_gt")
    for role in needed:
        if getattr(tm, role) is None:
            raise InputError(f"topic map {tm.source}: role {role} is null; the converter writes it")
    seq = open_sequence(root, sequence)
    rig = make_rig(read_perspective(seq.perspective), read_cam_to_pose(seq.cam_to_pose), camera_height_m)
    src_wh = rig.size_wh
    W, H = tuple(size_wh) if size_wh else src_wh
    K = resize_intrinsics(rig.K, src_wh, (W, H))
    stamps = read_timestamps(seq.timestamps)
    lo, hi = parse_frame_range(frames) if not isinstance(frames, tuple) else frames
    images = {f: p for f, p in list_frames(seq.image_dir).items() if (lo is None or f >= lo) and (hi is None or f < hi)}
    if not images:
        raise InputError(f"{seq.image_dir}: no image NNNNNNNNNN.png" + (f" in frames {frames}" if frames else ""))
    late = [f for f in images if f >= len(stamps)]
    if late:
        raise InputError(f"{seq.timestamps}: {len(stamps)} lines but image frame {late[0]} exists; "
                         "expected one timestamp line per image frame")
    fr = np.fromiter(images, dtype=np.int64)
    pose_frames, T_world_pose = read_poses(seq.poses)
    status, T_wp = assign_poses(fr, stamps, pose_frames, T_world_pose, interpolate)
    keep = [j for j, s in enumerate(status) if s in (POSED, INTERPOLATED)]
    if not keep:
        raise InputError(f"{seq.poses}: no image frame in {int(fr[0])}..{int(fr[-1])} has or can be given a pose "
                         f"(posed frames {int(pose_frames[0])}..{int(pose_frames[-1])})")
    cross = _cross_check(seq, rig, fr[keep], dict(zip(pose_frames.tolist(), T_world_pose)), log)
    labels = list_frames(seq.semantic_dir)
    bev = BevRelease(bev_gt, seq.name) if bev_gt is not None else None
    kept_frames = [int(fr[j]) for j in keep]
    _check_sizes([images[f] for f in kept_frames], src_wh, "image", colour=True)
    _check_sizes([labels[f] for f in kept_frames if f in labels], src_wh, "semantic label", colour=False)
    if bev is not None and bev.check(kept_frames) == 0:
        log(f"note: --bev-gt {bev_gt}: no mask {seq.name};NNNNNNNNNN.png for the written frames in {bev.mask_dir}")
    T_world_base = T_wp[keep] @ rig.T_pose_base
    T_world_odom = odom_origin(T_world_base[0])
    ctx = {"tm": tm, "W": W, "H": H, "src_wh": src_wh, "K": K, "compressed": bool(compressed),
           "jpeg_quality": int(jpeg_quality), "bev": bev, "camera_height_m": rig.camera_height_m}
    T_odom_base = np.stack([world_to_odom(T_world_odom, T) for T in T_world_base])
    lin, ang = twists_from_poses(T_odom_base, stamps[kept_frames])
    jobs = [(f, int(stamps[f]), T_odom_base[k], (lin[k], ang[k]), images[f], labels.get(f),
             bev is not None and bev.has(f)) for k, f in enumerate(kept_frames)]
    custom = {"skyeye.kitti360.sequence": seq.name, "skyeye.kitti360.frames": f"{kept_frames[0]}:{kept_frames[-1] + 1}",
              "skyeye.kitti360.size": f"{W}x{H}", "skyeye.kitti360.interpolate": str(bool(interpolate)),
              "skyeye.kitti360.camera_height_m": repr(float(rig.camera_height_m)),
              "skyeye.kitti360.T_world_odom": " ".join(repr(float(v)) for v in T_world_odom.reshape(-1))}
    bar = progress_bar(total=len(jobs), desc="kitti360-to-bag", unit="frame") if progress else None
    t_write = time.perf_counter()
    with BagWriter(out, overwrite=overwrite, custom_data=custom) as bag, \
            ThreadPoolExecutor(max_workers=max(1, int(workers))) as pool:
        s0 = jobs[0][1]
        bag.write(tm.extrinsics, M.MSGTYPE_TF, M.tf_message([(rig.T_base_cam, tm.base_frame, tm.camera_frame, s0)]), s0)
        pending: deque = deque()
        it = iter(jobs)
        for job in it:
            pending.append((job[1], pool.submit(_encode_frame, job, ctx)))
            if len(pending) >= _IN_FLIGHT:
                break
        while pending:
            stamp, fut = pending.popleft()
            for topic, mt, raw in fut.result():
                bag.add_topic(topic, mt)
                bag.write_raw(topic, raw, stamp)
            nxt = next(it, None)
            if nxt is not None:
                pending.append((nxt[1], pool.submit(_encode_frame, nxt, ctx)))
            if bar is not None:
                bar.update(1)
        counts = dict(bag.counts)
    if bar is not None:
        bar.close()
    elapsed = time.perf_counter() - t_write
    n_of = {s: status.count(s) for s in (POSED, INTERPOLATED, NO_POSE, OUTSIDE)}
    summary = {
        "path": str(out), "sequence": seq.name, "image_frames": len(fr), "written": len(jobs),
        "posed": n_of[POSED], "interpolated": n_of[INTERPOLATED], "dropped_no_pose": n_of[NO_POSE],
        "dropped_outside_posed_range": n_of[OUTSIDE], "labelled": sum(1 for j in jobs if j[5] is not None),
        "bev_gt": sum(1 for j in jobs if j[6]), "image_wh": [W, H], "source_wh": list(src_wh), "K": K.tolist(),
        "T_base_cam": rig.T_base_cam.tolist(), "cross_check": cross, "topics": counts,
        "frames_per_s": round(len(jobs) / max(elapsed, 1e-9), 2), "seconds": round(time.perf_counter() - t_start, 3),
    }
    if bev is not None:
        summary["bev_categories"] = bev.category_map or ("metadata: category indices = BEV ids" if bev.meta_path
                                                         else "no metadata_ortho.bin: PNG values = BEV ids")
    log(f"{seq.name}: {len(jobs)} of {len(fr)} frames written ({n_of[POSED]} posed, {n_of[INTERPOLATED]} interpolated; "
        f"dropped: {n_of[NO_POSE]} without a pose, {n_of[OUTSIDE]} outside the posed range), "
        f"{summary['labelled']} labelled, {summary['bev_gt']} with BEV GT -> {out}")
    return summary
