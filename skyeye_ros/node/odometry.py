"""Odometry buffer: ``nav_msgs/Odometry`` poses by stamp, interpolated at an image stamp (no rclpy).

:class:`OdomBuffer` keeps the last ``keep_s`` seconds of ``T_odom_base`` samples in stamp order. A lookup at an
image stamp interpolates between the two samples that bracket it (linear translation, SLERP rotation:
:func:`skyeye_core.geometry.interpolate_T`) when they are at most ``max_gap_s`` apart, returns a sample that
has exactly that stamp, and otherwise returns nothing: it never extrapolates past the newest (or before the
oldest) sample. :func:`odometry_to_T` reads a message; the buffer classifies every sample:

* ``ok``; ``duplicate`` (same stamp as the newest: ignored); ``out_of_order`` (older than the newest: dropped);
* ``invalid`` (NaN/Inf, or a non-unit quaternion): the buffer is cleared, the caller resets the map;
* ``jump``: farther than ``max_jump_m`` from the previous sample (a teleport or an odometry reset): the buffer
  restarts at the new sample so no interpolation spans the jump, and the caller resets the map.
"""

from __future__ import annotations

import bisect
import threading
from dataclasses import dataclass
from typing import Any

import numpy as np

from skyeye_core.geometry import interpolate_T, is_rigid, make_T, quat_to_R

__all__ = ["odometry_to_T", "OdomBuffer", "Lookup"]


def odometry_to_T(msg: Any) -> np.ndarray | None:
    """``T_odom_base`` (4, 4) of ``nav_msgs/Odometry.pose.pose``, or None when it is not a valid pose."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    t = np.array([p.x, p.y, p.z], dtype=np.float64)
    quat = np.array([q.x, q.y, q.z, q.w], dtype=np.float64)
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(quat))):
        return None
    try:
        return make_T(quat_to_R(quat), t)
    except ValueError:
        return None


@dataclass(frozen=True)
class Lookup:
    """Result of :meth:`OdomBuffer.lookup`: ``T`` (4, 4) or None, and why (``ok``, ``no_odometry``, ``before``,
    ``after``, ``gap``)."""

    T: np.ndarray | None
    reason: str


class OdomBuffer:
    """Thread-safe pose buffer (the executor adds, the worker looks up).

    Args:
        max_gap_s: interpolate only between samples at most this far apart.
        max_jump_m: a sample farther than this from the previous one is a jump.
        keep_s: how much history to keep behind the newest sample.
    """

    def __init__(self, max_gap_s: float, max_jump_m: float, keep_s: float = 2.0) -> None:
        self.max_gap_ns = int(round(max_gap_s * 1e9))
        self.max_jump_m = float(max_jump_m)
        self.keep_ns = int(round(max(keep_s, 2 * max_gap_s) * 1e9))
        self._stamps: list[int] = []
        self._poses: list[np.ndarray] = []
        self._cond = threading.Condition()
        self.received = 0

    def clear(self) -> None:
        with self._cond:
            self._stamps.clear()
            self._poses.clear()

    @property
    def newest_ns(self) -> int | None:
        with self._cond:
            return self._stamps[-1] if self._stamps else None

    def add(self, stamp_ns: int, T_odom_base: np.ndarray | None) -> str:
        """Add one sample (None = an invalid pose); returns its classification (module docstring)."""
        with self._cond:
            self.received += 1
            if T_odom_base is None or not is_rigid(T_odom_base, tol=1e-3):
                self._stamps.clear()
                self._poses.clear()
                return "invalid"
            if self._stamps:
                if stamp_ns == self._stamps[-1]:
                    return "duplicate"
                if stamp_ns < self._stamps[-1]:
                    return "out_of_order"
                if np.linalg.norm(T_odom_base[:3, 3] - self._poses[-1][:3, 3]) > self.max_jump_m:
                    self._stamps.clear()
                    self._poses.clear()
                    self._stamps.append(int(stamp_ns))
                    self._poses.append(np.array(T_odom_base, dtype=np.float64))
                    self._cond.notify_all()
                    return "jump"
            self._stamps.append(int(stamp_ns))
            self._poses.append(np.array(T_odom_base, dtype=np.float64))
            cut = bisect.bisect_left(self._stamps, self._stamps[-1] - self.keep_ns)
            if cut > 1:  # keep one sample older than the window so a stamp at its edge still brackets
                del self._stamps[: cut - 1]
                del self._poses[: cut - 1]
            self._cond.notify_all()
            return "ok"

    def wait_for(self, stamp_ns: int, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` until a sample at or after ``stamp_ns`` is in the buffer."""
        with self._cond:
            return self._cond.wait_for(lambda: bool(self._stamps) and self._stamps[-1] >= stamp_ns,
                                       timeout=max(0.0, timeout_s))

    def lookup(self, stamp_ns: int) -> Lookup:
        """``T_odom_base`` at ``stamp_ns`` (see the module docstring)."""
        with self._cond:
            if not self._stamps:
                return Lookup(None, "no_odometry")
            i = bisect.bisect_left(self._stamps, stamp_ns)
            if i < len(self._stamps) and self._stamps[i] == stamp_ns:
                return Lookup(self._poses[i].copy(), "ok")
            if i == 0:
                return Lookup(None, "before")
            if i == len(self._stamps):
                return Lookup(None, "after")
            t0, t1 = self._stamps[i - 1], self._stamps[i]
            if t1 - t0 > self.max_gap_ns:
                return Lookup(None, "gap")
            alpha = (stamp_ns - t0) / (t1 - t0)
            return Lookup(interpolate_T(self._poses[i - 1], self._poses[i], alpha), "ok")
