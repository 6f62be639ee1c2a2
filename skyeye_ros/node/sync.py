"""CameraInfo cache keyed by stamp and the image <-> CameraInfo matching policy (no rclpy).

ros-conventions.md section 3.3 ("by hand"): keep the last ``maxlen`` CameraInfo entries keyed
by ``stamp_ns``. For an image:

* ``exact``: use the entry with the image's stamp; wait up to ``wait_s`` for it to arrive
  (the two topics are delivered independently, so the info may come a little after the image).
* ``latest``: use the exact entry when present, else the newest one.

The chosen entry must be usable (a calibrated K) and describe an image of the same size,
otherwise :class:`~skyeye_ros.node.rejects.FrameRejected` names what was wrong.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from .rejects import FrameRejected

__all__ = ["SYNC_POLICIES", "CameraIntrinsics", "InfoCache"]

SYNC_POLICIES = ("exact", "latest")


@dataclass(frozen=True)
class CameraIntrinsics:
    """Intrinsics that go with one image.

    Attributes:
        K: (3, 3) float64 pixels of an image of size ``image_wh``.
        image_wh: (W, H) of the image the CameraInfo describes.
        stamp_ns: stamp of the CameraInfo (or of the image for parameter intrinsics).
        frame_id: the CameraInfo's frame.
        error: why this CameraInfo is unusable (then ``K`` is None), else None.
    """

    K: np.ndarray | None
    image_wh: tuple[int, int] | None
    stamp_ns: int
    frame_id: str
    error: str | None = None


def _fmt_stamp(stamp_ns: int) -> str:
    return f"{stamp_ns // 1_000_000_000}.{stamp_ns % 1_000_000_000:09d}"


class InfoCache:
    """Thread-safe cache of recent CameraInfo (the newest ``maxlen``) keyed by stamp."""

    def __init__(self, maxlen: int = 10, topic: str = "camera_info") -> None:
        self._maxlen = int(maxlen)
        self._topic = topic
        self._cond = threading.Condition()
        self._entries: OrderedDict[int, CameraIntrinsics] = OrderedDict()
        self._newest: CameraIntrinsics | None = None

    def add(self, entry: CameraIntrinsics) -> None:
        """Store an entry (usable or not); the oldest beyond ``maxlen`` are forgotten."""
        with self._cond:
            self._entries.pop(entry.stamp_ns, None)
            self._entries[entry.stamp_ns] = entry
            while len(self._entries) > self._maxlen:
                self._entries.popitem(last=False)
            if self._newest is None or entry.stamp_ns >= self._newest.stamp_ns:
                self._newest = entry
            self._cond.notify_all()

    @property
    def topic(self) -> str:
        """The CameraInfo topic (resolved), as named in the messages."""
        return self._topic

    def clear(self) -> None:
        with self._cond:
            self._entries.clear()
            self._newest = None

    def __len__(self) -> int:
        return len(self._entries)

    def lookup(self, stamp_ns: int, image_wh: tuple[int, int], policy: str, wait_s: float = 0.0) -> CameraIntrinsics:
        """The usable CameraInfo for an image of size ``image_wh`` (W, H) stamped ``stamp_ns``.

        Raises:
            FrameRejected: ``no_camera_info``, ``camera_info`` (unusable entry) or ``size_mismatch``.
        """
        if policy not in SYNC_POLICIES:
            raise ValueError(f"info_sync must be one of {SYNC_POLICIES}, got {policy!r}")
        with self._cond:
            if policy == "exact":
                self._cond.wait_for(lambda: stamp_ns in self._entries, timeout=wait_s)
                entry = self._entries.get(stamp_ns)
                if entry is None:
                    have = ", ".join(_fmt_stamp(s) for s in sorted(self._entries)[-3:]) or "none received yet"
                    raise FrameRejected(
                        "no_camera_info",
                        f"no {self._topic} with the image stamp {_fmt_stamp(stamp_ns)} "
                        f"(newest infos: {have}); set info_sync:=latest if the camera stamps them differently",
                    )
            else:
                entry = self._entries.get(stamp_ns)
                if entry is None:
                    self._cond.wait_for(lambda: self._newest is not None, timeout=wait_s)
                    entry = self._newest
                if entry is None:
                    raise FrameRejected("no_camera_info", f"no {self._topic} received yet")
        if entry.error is not None:
            raise FrameRejected("camera_info", f"{self._topic} stamp {_fmt_stamp(entry.stamp_ns)}: {entry.error}")
        if tuple(entry.image_wh) != tuple(image_wh):
            raise FrameRejected(
                "size_mismatch",
                f"image is {image_wh[0]}x{image_wh[1]} but {self._topic} (stamp {_fmt_stamp(entry.stamp_ns)}) "
                f"describes {entry.image_wh[0]}x{entry.image_wh[1]}",
            )
        return entry
