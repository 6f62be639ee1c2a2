"""Why a frame was rejected, and an error log throttled per reason (plain Python, no rclpy).

Every bad input leaves the node alive: the callback or the worker raises
:class:`FrameRejected` (an :class:`~skyeye_core.errors.InputError`) with a reason key, the node
counts it in diagnostics under that key and logs it through :class:`RejectLog`, which prints the
first occurrence of each reason at once and then at most one line per ``period_s`` per reason
(with the number suppressed in between), so one bad stream cannot flood the log while a second,
different problem still shows up immediately.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from skyeye_core.errors import InputError

__all__ = ["REASONS", "FrameRejected", "RejectLog"]

# Reason keys as they appear in diagnostics (``rejected_<key>``).
REASONS: tuple[str, ...] = (
    "image",  # Image/CompressedImage not convertible: encoding, short data, undecodable JPEG
    "empty_frame_id",  # header.frame_id is ''
    "no_camera_info",  # no CameraInfo for this stamp (exact) or none at all (latest)
    "camera_info",  # the matching CameraInfo is unusable (uncalibrated K[0] == 0, ...)
    "size_mismatch",  # image size disagrees with its CameraInfo
    "inference",  # the model raised on this frame
    "internal",  # anything else (a bug): still counted, the node keeps running
)


class FrameRejected(InputError):
    """A frame the node could not use; ``reason`` is one of :data:`REASONS`."""

    def __init__(self, reason: str, message: str) -> None:
        if reason not in REASONS:
            raise ValueError(f"unknown reject reason {reason!r}; expected one of {REASONS}")
        super().__init__(message)
        self.reason = reason


class RejectLog:
    """Error log throttled per reason key.

    Args:
        log: callable taking one message string (e.g. ``node.get_logger().error``).
        period_s: at most one line per reason per ``period_s`` seconds.
        clock: monotonic clock in seconds (injectable for tests).
        prefix: start of every line (``frame dropped`` for the drop log).
    """

    def __init__(self, log: Callable[[str], object], period_s: float = 5.0, clock: Callable[[], float] = time.monotonic,
                 prefix: str = "frame rejected"):
        self._log = log
        self._prefix = prefix
        self._period_s = float(period_s)
        self._clock = clock
        self._lock = threading.Lock()
        self._last_s: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}

    def report(self, reason: str, message: str) -> bool:
        """Log ``message`` unless ``reason`` was logged less than ``period_s`` ago; True if logged."""
        now = self._clock()
        with self._lock:
            last = self._last_s.get(reason)
            if last is not None and now - last < self._period_s:
                self._suppressed[reason] = self._suppressed.get(reason, 0) + 1
                return False
            n = self._suppressed.pop(reason, 0)
            self._last_s[reason] = now
        suffix = f" ({n} more like this in the last {now - last:.1f} s)" if n and last is not None else ""
        self._log(f"{self._prefix} [{reason}]: {message}{suffix}")
        return True
