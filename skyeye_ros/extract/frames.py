"""Second pass over one bag: decode, resize and write the planned frame files.

Each message that the plan uses becomes one file job (RGB, FV label, depth GT or BEV GT);
jobs run inline or on a thread pool (OpenCV releases the GIL while it resizes and encodes).
Files that already exist in the staging directory are skipped (resume).
"""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import cv2
import numpy as np

from skyeye_core.data import ExtractWriter
from skyeye_core.errors import InputError
from skyeye_core.geometry import GridSpec

from ..bag import header_stamp_ns, open_bag
from ..convert import compressed_to_numpy, image_to_numpy, image_to_rgb, occupancy_to_bev
from .bev import bev_to_grid
from .index import Roles

__all__ = ["FrameJobs", "write_bag_frames"]


@dataclass
class FrameJobs:
    """What to write from one bag: stamp -> frame index per stream (owned frames only)."""

    rgb: dict
    fv_semantic: dict
    depth_gt: dict
    bev_gt: dict

    def total(self) -> int:
        return len(self.rgb) + len(self.fv_semantic) + len(self.depth_gt) + len(self.bev_gt)


def _resize(arr: np.ndarray, out_wh: tuple[int, int], nearest: bool) -> np.ndarray:
    h, w = arr.shape[:2]
    if (w, h) == tuple(out_wh):
        return np.ascontiguousarray(arr)
    if nearest:
        interp = cv2.INTER_NEAREST
    else:
        interp = cv2.INTER_AREA if out_wh[0] < w and out_wh[1] < h else cv2.INTER_LINEAR
    return cv2.resize(np.ascontiguousarray(arr), tuple(int(v) for v in out_wh), interpolation=interp)


def _depth_m(msg) -> np.ndarray:
    arr = image_to_numpy(msg)
    if arr.dtype == np.uint16:
        return arr.astype(np.float32) / 1000.0
    return np.asarray(arr, dtype=np.float32)


class _Runner:
    def __init__(self, workers: int):
        self.pool = ThreadPoolExecutor(workers) if workers > 1 else None
        self.sem = threading.BoundedSemaphore(4 * workers) if self.pool else None
        self.futures = []
        self.error: BaseException | None = None

    def submit(self, fn, *args) -> None:
        if self.pool is None:
            fn(*args)
            return
        self.sem.acquire()
        fut = self.pool.submit(fn, *args)
        fut.add_done_callback(lambda f: self.sem.release())
        self.futures.append(fut)
        if len(self.futures) > 256:
            self._reap(done_only=True)

    def _reap(self, done_only: bool) -> None:
        keep = []
        for f in self.futures:
            if done_only and not f.done():
                keep.append(f)
                continue
            f.result()  # re-raises a worker error here
        self.futures = keep

    def close(self) -> None:
        if self.pool is not None:
            try:
                self._reap(done_only=False)
            finally:
                self.pool.shutdown(wait=True)


def write_bag_frames(path: str, roles: Roles, jobs: FrameJobs, writer: ExtractWriter, out_wh: tuple[int, int],
                     grid: GridSpec, workers: int = 1, progress=None) -> int:
    """Write the files of ``jobs`` from bag ``path``; returns the number of files written.

    Raises:
        InputError: a planned message does not decode (naming topic and stamp).
    """
    pending = {k: {s: i for s, i in getattr(jobs, k).items() if not writer.exists(k, i)} for k in
               ("rgb", "fv_semantic", "depth_gt", "bev_gt")}
    skipped = jobs.total() - sum(len(v) for v in pending.values())
    if progress is not None and skipped:
        progress.update(skipped)
    if not any(pending.values()):
        return 0
    kind_of = {roles.image: "rgb", roles.fv_semantic: "fv_semantic", roles.depth_gt: "depth_gt", roles.bev_gt: "bev_gt"}
    kind_of.pop(None, None)
    topics = [t for t, k in kind_of.items() if pending[k]]
    written = 0

    def job(kind: str, index: int, msg, topic: str, stamp: int) -> None:
        try:
            if kind == "rgb":
                rgb = compressed_to_numpy(msg) if roles.compressed else image_to_rgb(msg)
                if rgb.ndim == 2:
                    rgb = np.repeat(rgb[:, :, None], 3, axis=2)
                writer.write_rgb(index, _resize(rgb, out_wh, nearest=False))
            elif kind == "fv_semantic":
                writer.write_fv_semantic(index, _resize(image_to_numpy(msg), out_wh, nearest=True))
            elif kind == "depth_gt":
                writer.write_depth_gt(index, _resize(_depth_m(msg), out_wh, nearest=True))
            else:
                bev, info = occupancy_to_bev(msg)
                writer.write_bev_gt(index, bev_to_grid(bev.view(np.uint8), info, grid))
        except InputError as exc:
            raise InputError(f"{path}: topic {topic} stamp {stamp}: {exc}") from None
        if progress is not None:
            progress.update(1)

    runner = _Runner(workers)
    try:
        with open_bag(path) as (reader, _):
            it = reader.raw_messages(topics)
            while any(pending.values()):
                try:
                    topic, msgtype, _, raw = next(it)
                except (StopIteration, InputError):  # end, or the damage the first pass recorded
                    break
                kind = kind_of[topic]
                msg = reader.deserialize(raw, msgtype, topic)
                stamp = header_stamp_ns(msg)
                index = pending[kind].pop(stamp, None)
                if index is None:
                    continue
                runner.submit(job, kind, index, msg, topic, stamp)
                written += 1
    finally:
        runner.close()
    return written
