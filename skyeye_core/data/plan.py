"""The extract plan: which image becomes which frame, with which pose, label and scene.

Pure numpy: :class:`BagIndex` holds what a first pass over one bag learned (stamps of each
stream, odometry poses, intrinsics); :func:`plan_extract` synchronises the streams and
returns the frames to write plus a :class:`Summary` of everything dropped and why. The same
inputs always give the same plan, so shards of one extract agree on frame indices.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ..errors import InputError
from .scenes import split_scenes
from .sync import build_pose_track, clean_stamps, match_stamps
from .windows import WindowConfig

__all__ = ["ExtractConfig", "BagIndex", "PlannedFrame", "Summary", "plan_extract"]


@dataclass(frozen=True)
class ExtractConfig:
    """Options of ``skyeye extract``.

    Attributes:
        size_wh: output image size (W, H); None keeps the recorded size.
        every: keep every N-th frame of each scene.
        label_tolerance_ms: 0 matches FV labels by exact header stamp; otherwise the nearest
            label within this many milliseconds.
        gt_tolerance_ms: the same for depth_gt and bev_gt.
        scene_gap_s: a step between consecutive images larger than this starts a new scene.
        odom_max_gap_s: odometry is not interpolated across a gap wider than this (frames
            inside are dropped and a new scene starts).
        allow_intrinsics_change: accept CameraInfo that changes mid-bag (per-frame K is stored).
        require_labels: a bag without the fv_semantic topic is an error.
        png_compression: zlib level 0..9 of the PNG files.
        intrinsics_from: ``P`` (rectified projection) or ``K`` of CameraInfo.
        grid: ``paper`` or ``lite``, the grid of bev_gt/ and pseudolabels/; None: that of the
            bag's BEV GT, else paper.
        windows: window offsets (skyeye_core.data.windows.WindowConfig); the extract's
            ``windows.json`` is the one source of the pseudolabel window (``skyeye pseudolabel``
            reads it).
    """

    size_wh: tuple[int, int] | None = None
    every: int = 1
    label_tolerance_ms: float = 0.0
    gt_tolerance_ms: float = 0.0
    scene_gap_s: float = 1.0
    odom_max_gap_s: float = 0.5
    allow_intrinsics_change: bool = False
    require_labels: bool = True
    png_compression: int = 1
    intrinsics_from: Literal["P", "K"] = "P"
    grid: Literal["paper", "lite"] | None = None
    windows: WindowConfig = field(default_factory=WindowConfig)

    def __post_init__(self) -> None:
        if self.every < 1:
            raise ValueError(f"every must be >= 1, got {self.every}")
        if self.size_wh is not None and (len(self.size_wh) != 2 or min(self.size_wh) < 1):
            raise ValueError(f"size_wh must be two positive ints, got {self.size_wh}")
        if self.label_tolerance_ms < 0 or self.gt_tolerance_ms < 0:
            raise ValueError("tolerances must be >= 0")
        if self.scene_gap_s <= 0 or self.odom_max_gap_s <= 0:
            raise ValueError("scene_gap_s and odom_max_gap_s must be > 0")
        if not 0 <= self.png_compression <= 9:
            raise ValueError(f"png_compression must be 0..9, got {self.png_compression}")
        if self.intrinsics_from not in ("P", "K"):
            raise ValueError(f"intrinsics_from must be P or K, got {self.intrinsics_from!r}")
        if self.grid not in (None, "paper", "lite"):
            raise ValueError(f"grid must be paper, lite or None, got {self.grid!r}")


@dataclass
class BagIndex:
    """What the first pass over one bag found (all stamps int64 ns, arrival order).

    Attributes:
        name: the bag path as given.
        image_stamps_ns: (N,) header stamps of the (valid) image messages.
        label_stamps_ns, depth_stamps_ns, bev_stamps_ns: (L,) stamps of the FV labels,
            depth GT and BEV GT messages (empty when the topic is absent).
        odom_stamps_ns: (M,) and odom_T (M, 4, 4) ``T_odom_base`` of the parsed odometry.
        intrinsics: list of ``(stamp_ns, K (3, 3), (W, H))`` from CameraInfo.
        rejected: counts of messages rejected while reading, by reason.
        damage: description of bag damage (reading stopped there), or None.
    """

    name: str
    image_stamps_ns: np.ndarray
    odom_stamps_ns: np.ndarray
    odom_T: np.ndarray
    intrinsics: list
    label_stamps_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    depth_stamps_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    bev_stamps_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    rejected: Counter = field(default_factory=Counter)
    damage: str | None = None


@dataclass(frozen=True)
class PlannedFrame:
    """One frame of the plan.

    Attributes:
        index: frame index in the extract.
        bag: index into the bag list.
        stamp_ns: image header stamp.
        scene: scene id.
        T_odom_base: (4, 4) odometry pose interpolated at ``stamp_ns``.
        label_stamp_ns / depth_stamp_ns / bev_stamp_ns: matched message stamps or None.
        K_src: (3, 3) intrinsics of the recorded image; src_wh: its (W, H).
    """

    index: int
    bag: int
    stamp_ns: int
    scene: int
    T_odom_base: np.ndarray
    label_stamp_ns: int | None
    depth_stamp_ns: int | None
    bev_stamp_ns: int | None
    K_src: np.ndarray
    src_wh: tuple[int, int]


@dataclass
class Summary:
    """Counts of dropped or skipped messages per (bag, reason), plus free-form notes."""

    counts: Counter = field(default_factory=Counter)
    notes: list = field(default_factory=list)

    def add(self, bag: str, reason: str, n: int = 1) -> None:
        if n:
            self.counts[(bag, reason)] += int(n)

    def dropped_frames(self) -> int:
        """Images that did not become frames (duplicates, rejected, not covered by odometry)."""
        return sum(n for (_, r), n in self.counts.items() if r.startswith("image") and ("dropped" in r or "rejected" in r))

    def lines(self) -> list[str]:
        out = [f"{bag}: {n} {reason}" for (bag, reason), n in sorted(self.counts.items())]
        return out + list(self.notes)

    def to_json(self) -> dict:
        return {"counts": [{"bag": b, "reason": r, "count": n} for (b, r), n in sorted(self.counts.items())], "notes": list(self.notes)}


def _same_K(a: tuple, b: tuple) -> bool:
    return a[1] == b[1] and np.allclose(a[0], b[0], rtol=1e-6, atol=1e-6)


def _intrinsics_for(bag: BagIndex, stamps: np.ndarray, allow_change: bool, summary: Summary) -> list[tuple]:
    infos = bag.intrinsics
    if not infos:
        raise InputError(f"{bag.name}: no valid CameraInfo message; expected the camera_info role to carry calibrated intrinsics")
    first = (infos[0][1], tuple(infos[0][2]))
    changed = [i for i in infos if not _same_K((i[1], tuple(i[2])), first)]
    if changed and not allow_change:
        s, K, wh = changed[0]
        raise InputError(
            f"{bag.name}: camera_info changes mid-bag at stamp {s} (K {np.round(K, 3).reshape(9).tolist()} size {list(wh)}"
            f" vs {np.round(first[0], 3).reshape(9).tolist()} size {list(first[1])}); pass --allow-intrinsics-change to accept"
        )
    if not changed:
        return [first] * len(stamps)
    summary.notes.append(f"{bag.name}: intrinsics change mid-bag ({len(changed)} CameraInfo differ); per-frame K stored")
    st = np.array([i[0] for i in infos], dtype=np.int64)
    order = np.argsort(st, kind="stable")
    st = st[order]
    pos = np.clip(np.searchsorted(st, stamps, side="right") - 1, 0, len(st) - 1)
    return [(infos[order[p]][1], tuple(infos[order[p]][2])) for p in pos]


def plan_extract(bags: list[BagIndex], cfg: ExtractConfig) -> tuple[list[PlannedFrame], Summary]:
    """Synchronise every bag's streams into frames.

    Images are sorted by header stamp (duplicates dropped); the odometry pose is
    interpolated at each image stamp (frames it does not cover are dropped, never
    extrapolated); FV labels, depth and BEV GT are matched by stamp; scenes split at each bag,
    at image gaps and at odometry gaps; ``every`` subsamples within each scene.

    Raises:
        InputError: a bag has no valid odometry, or intrinsics change and that is not allowed.
    """
    summary = Summary()
    rows: list[dict] = []
    odom_gaps: dict[int, list] = {}
    label_tol = int(round(cfg.label_tolerance_ms * 1e6))
    gt_tol = int(round(cfg.gt_tolerance_ms * 1e6))
    for b, bag in enumerate(bags):
        for reason, n in sorted(bag.rejected.items()):
            summary.add(bag.name, reason, n)
        if bag.damage:
            summary.notes.append(f"{bag.name}: DAMAGED: {bag.damage}; frames before the damage kept")
        track, oc = build_pose_track(bag.odom_stamps_ns, bag.odom_T, int(round(cfg.odom_max_gap_s * 1e9)))
        summary.add(bag.name, "odometry messages with duplicate stamp (first kept)", oc["duplicate"])
        summary.add(bag.name, "odometry messages out of order (sorted by stamp)", oc["out_of_order"])
        summary.add(bag.name, "odometry messages with a non-rigid or non-finite pose (dropped)", oc["invalid"])
        if len(track) == 0:
            raise InputError(f"{bag.name}: odometry topic has no valid pose (all {len(bag.odom_stamps_ns)} messages rejected)")
        odom_gaps[b] = track.gaps()
        if odom_gaps[b]:
            summary.notes.append(f"{bag.name}: {len(odom_gaps[b])} odometry gap(s) wider than {cfg.odom_max_gap_s} s (new scene after each)")
        keep, rep = clean_stamps(bag.image_stamps_ns)
        summary.add(bag.name, "images with a duplicate stamp (dropped)", rep.duplicates)
        summary.add(bag.name, "images out of order (sorted by stamp)", rep.out_of_order)
        stamps = np.asarray(bag.image_stamps_ns, dtype=np.int64)[keep]
        poses, ok = [], np.zeros(stamps.size, bool)
        for j, s in enumerate(stamps):
            T, why = track.interpolate(int(s))
            if T is None:
                summary.add(bag.name, f"images dropped: {why}")
            else:
                ok[j] = True
                poses.append(T)
        stamps = stamps[ok]
        if stamps.size == 0:
            summary.notes.append(f"{bag.name}: no image has an odometry pose; bag contributes no frames")
            continue
        Ks = _intrinsics_for(bag, stamps, cfg.allow_intrinsics_change, summary)

        def matched(ref: np.ndarray, tol: int, what: str, bag: BagIndex = bag, stamps: np.ndarray = stamps) -> np.ndarray:
            ref_keep, r = clean_stamps(ref)
            summary.add(bag.name, f"{what} messages with a duplicate stamp (dropped)", r.duplicates)
            uref = np.asarray(ref, dtype=np.int64)[ref_keep]
            m = match_stamps(stamps, uref, tol)
            summary.add(bag.name, f"{what} messages matching no kept image (unused)", uref.size - int(np.sum(m >= 0)))
            return np.where(m >= 0, uref[np.maximum(m, 0)], -1)

        lab = matched(bag.label_stamps_ns, label_tol, "fv_semantic")
        dep = matched(bag.depth_stamps_ns, gt_tol, "depth_gt") if len(bag.depth_stamps_ns) else np.full(stamps.size, -1)
        bev = matched(bag.bev_stamps_ns, gt_tol, "bev_gt") if len(bag.bev_stamps_ns) else np.full(stamps.size, -1)
        for j, s in enumerate(stamps):
            rows.append(dict(bag=b, stamp_ns=int(s), T=poses[j], lab=int(lab[j]), dep=int(dep[j]), bev=int(bev[j]), K=Ks[j]))
    if not rows:
        return [], summary
    scene = split_scenes(
        np.array([r["stamp_ns"] for r in rows], np.int64),
        np.array([r["bag"] for r in rows], np.int64),
        int(round(cfg.scene_gap_s * 1e9)),
        odom_gaps,
    )
    frames: list[PlannedFrame] = []
    pos_in_scene = 0
    for j, r in enumerate(rows):
        pos_in_scene = 0 if j == 0 or scene[j] != scene[j - 1] else pos_in_scene + 1
        if pos_in_scene % cfg.every:
            continue
        opt = lambda v: None if v < 0 else int(v)  # noqa: E731
        frames.append(PlannedFrame(
            index=len(frames), bag=r["bag"], stamp_ns=r["stamp_ns"], scene=int(scene[j]), T_odom_base=r["T"],
            label_stamp_ns=opt(r["lab"]), depth_stamp_ns=opt(r["dep"]), bev_stamp_ns=opt(r["bev"]),
            K_src=np.asarray(r["K"][0], dtype=np.float64), src_wh=tuple(int(v) for v in r["K"][1]),
        ))
    if cfg.every > 1:
        summary.notes.append(f"--every {cfg.every}: kept {len(frames)} of {len(rows)} synchronised images")
    # renumber scenes densely after subsampling
    ids = {s: k for k, s in enumerate(dict.fromkeys(f.scene for f in frames))}
    frames = [PlannedFrame(**{**f.__dict__, "scene": ids[f.scene]}) for f in frames]
    return frames, summary
