"""``extract(bags, out, ...)``: recorded drives -> the extract directory (DESIGN.md section 4).

Two passes per bag: :func:`.index.scan_bag` reads stamps, odometry, intrinsics and extrinsics;
:func:`skyeye_core.data.plan_extract` synchronises them into a deterministic plan (frame
indices, poses, scenes); :func:`.frames.write_bag_frames` writes the planned files into the
staging directory; the metadata is written last and the directory renamed into place.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skyeye_core.config import config_to_dict
from skyeye_core.data import (
    ExtractConfig,
    ExtractWriter,
    FrameRecord,
    Summary,
    build_windows,
    merge_shards,
    plan_extract,
    shard_dir,
    shard_range,
)
from skyeye_core.data.extract import SCHEMA_VERSION
from skyeye_core.data.manifest import build_manifest
from skyeye_core.errors import InputError
from skyeye_core.geometry import NAMED_GRIDS, resize_intrinsics
from skyeye_core.progress import progress

from ..bag import is_salvageable, load_topic_map, lookup_transform, resolve_bag_path
from .frames import FrameJobs, write_bag_frames
from .index import BagScan, scan_bag

__all__ = ["ExtractResult", "extract", "merge"]


@dataclass(frozen=True)
class ExtractResult:
    """Outcome of :func:`extract`: where it went, how many frames, what was dropped."""

    path: Path
    num_frames: int
    num_written: int
    summary: Summary
    up_to_date: bool = False


def _bag_size(p: Path) -> int:
    return sum(f.stat().st_size for f in p.rglob("*") if f.is_file()) if p.is_dir() else p.stat().st_size


def _T_base_cam(scan: BagScan, tm, override: np.ndarray | None) -> np.ndarray:
    if override is not None:
        return np.asarray(override, dtype=np.float64)
    base = scan.odom_child_frame or tm.base_frame
    frames = {f for pc in scan.transforms for f in pc}
    cam = scan.image_frame_id if scan.image_frame_id in frames else tm.camera_frame
    try:
        return lookup_transform(scan.transforms, base, cam)
    except InputError as exc:
        raise InputError(f"{scan.index.name}: topic {scan.roles.extrinsics or tm.extrinsics}: {exc}") from None


def _progress(total: int | None, desc: str, enabled: bool):
    return progress(total=total, desc=desc, unit="msg" if total is None else "file", enabled=enabled, leave=False)


def extract(bags: list[str | Path], out: str | Path, topics: str | Path | None = None,
            config: ExtractConfig | None = None, shard: tuple[int, int] | None = None, workers: int = 1,
            overwrite: bool = False, T_base_cam: np.ndarray | None = None, progress: bool = True,
            log=print) -> ExtractResult:
    """Extract frames, poses, labels and windows from ``bags`` into ``out``.

    Args:
        bags: rosbag2 directories / .mcap / ROS 1 .bag files; each bag starts a new scene.
        out: extract directory (staged in ``out.partial``; with ``shard`` in ``out.shard-i-of-n``).
        topics: topic map YAML (None: msg_configs/topics_default.yaml).
        config: synchronisation, size, subsampling, grid, intrinsics and window options (None:
            ``ExtractConfig()``; ``skyeye extract --config YAML`` loads one).
        shard: ``(i, n)``: write only the i-th of n contiguous blocks of frames.
        workers: threads that decode/resize/encode frames.
        T_base_cam: (4, 4) extrinsics overriding ``/tf_static``.
        log: where summary lines go.
    Raises:
        InputError: missing roles, no usable odometry, changing intrinsics, bad extrinsics, ...
    """
    config = ExtractConfig() if config is None else config
    bags = [Path(b) for b in bags]
    if not bags:
        raise InputError("no bag given; expected one or more rosbag2 directories or .mcap/.bag files")
    grid, intrinsics_from = config.grid, config.intrinsics_from
    for b in bags:
        if not is_salvageable(b):
            resolve_bag_path(b)  # InputError for a path that is not a bag, before any progress output
    tm = load_topic_map(topics)
    out = Path(out)
    target = shard_dir(out, *shard) if shard else out
    fingerprint = {
        "schema_version": SCHEMA_VERSION,
        "bags": [{"path": str(b), "bytes": _bag_size(b)} for b in bags],
        "topic_map": {**tm.roles(), "base_frame": tm.base_frame, "camera_frame": tm.camera_frame},
        "options": {k: v for k, v in config_to_dict(config).items() if k not in ("grid", "intrinsics_from")},
        "grid": grid,
        "intrinsics_from": intrinsics_from,
        "T_base_cam_override": None if T_base_cam is None else np.asarray(T_base_cam).reshape(16).tolist(),
    }
    if not overwrite and ExtractWriter.is_complete(target, fingerprint):
        n = int(json.loads((target / "manifest.json").read_text())["num_frames"])
        log(f"{target}: already complete with these inputs and options; nothing to do")
        return ExtractResult(target, n, 0, Summary(), up_to_date=True)
    if target.exists() and not overwrite:
        raise InputError(f"{target}: already exists (from other inputs or options); pass --overwrite or choose another --out")
    # ---- pass 1: index every bag ---------------------------------------------------------
    scans: list[BagScan] = []
    with _progress(None, "index", progress) as bar:
        for b in bags:
            scans.append(scan_bag(b, tm, require_labels=config.require_labels,
                                  need_extrinsics=T_base_cam is None, intrinsics_from=intrinsics_from, progress=bar))
    T_bc = [_T_base_cam(s, tm, T_base_cam) for s in scans]
    for s, T in zip(scans[1:], T_bc[1:]):
        if not np.allclose(T, T_bc[0], atol=1e-6):
            raise InputError(f"{s.index.name}: camera extrinsics T_base_cam differ from those of {scans[0].index.name}; "
                             "extract bags of different rigs separately")
    for s in scans:
        if s.image_wh and s.index.intrinsics and tuple(s.index.intrinsics[0][2]) != tuple(s.image_wh):
            wh = s.index.intrinsics[0][2]
            raise InputError(f"{s.index.name}: topic {s.roles.camera_info}: width/height {wh[0]}x{wh[1]} but the images "
                             f"on {s.roles.image} are {s.image_wh[0]}x{s.image_wh[1]}; expected the same size")
    grid_names = {s.bev_grid for s in scans if s.bev_grid}
    grid_name = grid or (sorted(grid_names)[0] if grid_names else "paper")
    grid_spec = NAMED_GRIDS[grid_name]
    # ---- plan -------------------------------------------------------------------------------
    planned, summary = plan_extract([s.index for s in scans], config)
    for s in scans:
        summary.notes.extend(s.notes)
    if not planned:
        raise InputError(f"{', '.join(map(str, bags))}: no image could be synchronised with odometry; "
                         + ("; ".join(summary.lines()) or "no images"))
    out_wh = tuple(config.size_wh) if config.size_wh else planned[0].src_wh
    Ks = [resize_intrinsics(f.K_src, f.src_wh, out_wh) for f in planned]
    per_frame_K = any(not np.allclose(K, Ks[0]) for K in Ks)
    n = len(planned)
    owned = shard_range(n, *shard) if shard else range(n)
    writer = ExtractWriter(target, fingerprint, overwrite=overwrite, png_compression=config.png_compression)
    # ---- pass 2: frame files ----------------------------------------------------------------
    jobs = [FrameJobs({}, {}, {}, {}) for _ in bags]
    for f in planned:
        if f.index not in owned:
            continue
        j = jobs[f.bag]
        j.rgb[f.stamp_ns] = f.index
        for kind, s in (("fv_semantic", f.label_stamp_ns), ("depth_gt", f.depth_stamp_ns), ("bev_gt", f.bev_stamp_ns)):
            if s is not None:
                getattr(j, kind)[s] = f.index
    written = 0
    with _progress(sum(j.total() for j in jobs), "extract", progress) as bar:
        for b, s, j in zip(bags, scans, jobs):
            if j.total():
                written += write_bag_frames(str(b), s.roles, j, writer, out_wh, grid_spec, workers=workers, progress=bar)
    # ---- metadata + publish -----------------------------------------------------------------
    T0 = T_bc[0]
    records = [
        FrameRecord(
            index=f.index, stamp_ns=f.stamp_ns, scene=f.scene, T_odom_cam=f.T_odom_base @ T0,
            labelled=f.label_stamp_ns is not None,
            has={"rgb": True, "fv_semantic": f.label_stamp_ns is not None, "depth_gt": f.depth_stamp_ns is not None,
                 "bev_gt": f.bev_stamp_ns is not None},
            bag=f.bag,
        )
        for f in planned
    ]
    windows = build_windows(np.array([r.scene for r in records]), np.array([r.labelled for r in records]), config.windows)
    manifest = build_manifest(
        source={"bags": [str(b) for b in bags], "topic_map": fingerprint["topic_map"],
                "image_topics": [s.roles.image for s in scans], "intrinsics_from": intrinsics_from},
        image_wh=out_wh, source_image_wh=planned[0].src_wh, K=Ks[0], per_frame_K=per_frame_K, T_base_cam=T0,
        grid_name=grid_name, grid=grid_spec, records=records, windows=windows, summary=summary.to_json(),
        options=fingerprint["options"],
    )
    if shard:
        manifest["shard"] = {"index": shard[0], "count": shard[1], "frames": [owned.start, owned.stop]}
    frame_K = {i: K for i, K in enumerate(Ks)} if per_frame_K else None
    writer.finish(manifest, records, windows, config.windows, frame_K, owned if shard else None)
    for line in summary.lines():
        log(f"  {line}")
    log(f"{target}: {n} frames ({manifest['num_labelled']} labelled, {manifest['num_scenes']} scenes, "
        f"{manifest['num_implicit_windows']} implicit windows)" + (f", shard {shard[0]}/{shard[1]}: frames {owned.start}..{owned.stop - 1}" if shard else "")
        + f"; {summary.dropped_frames()} images dropped")
    return ExtractResult(target, n, written, summary)


def merge(out: str | Path, shards: list[str | Path] | None = None, overwrite: bool = False, log=print) -> Path:
    """Merge the shard directories of ``out`` (``out.shard-i-of-n``) into the extract ``out``."""
    path = merge_shards(Path(out), [Path(s) for s in shards] if shards else None, overwrite=overwrite)
    log(f"{path}: merged")
    return path
