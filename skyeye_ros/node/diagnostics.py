"""Counters, rates and latency percentiles of the node, and the ``/diagnostics`` message.

:class:`NodeStats` is plain Python and thread-safe (callbacks and the worker update it);
:func:`diagnostic_array` turns one :meth:`NodeStats.snapshot` into a
``diagnostic_msgs/DiagnosticArray`` (ros-conventions.md section 3.6: input rate, output rate,
frames dropped as stale, frames rejected as bad, p50/p95 latency from stamp to publish, the
ONNX provider).

Every frame the image callback sees is counted once in ``frames_received`` and ends in exactly one of
``frames_published``, ``frames_dropped_<busy|stale|shutdown>`` or ``rejected_<reason>``; the at most two frames
between (one waiting in the slot, one in the worker) are ``frames_in_flight``, so in every snapshot
``frames_received == frames_published + frames_dropped + frames_in_flight``.
"""

from __future__ import annotations

import threading
import time
from collections import Counter, deque
from collections.abc import Callable

import numpy as np

from .rejects import REASONS

__all__ = ["DROP_REASONS", "NodeStats", "StatsSnapshot", "diagnostic_array"]

# Why a good frame was not run (``frames_dropped_<reason>``); bad input is ``rejected_<reason>`` (rejects.REASONS).
DROP_REASONS: tuple[str, ...] = (
    "busy",  # replaced in the one-frame slot by a newer frame while the worker was running the model
    "stale",  # stamp older than a frame already taken (out of order); the newer frame was served
    "shutdown",  # waiting in the slot when the node was deactivated
)


class StatsSnapshot(dict):
    """``{key: value}`` of one report (values are numbers or strings), plus ``level`` and ``message``."""

    level: int = 0
    message: str = ""


class NodeStats:
    """What the node counts. Rates are over the last ``window_s`` seconds.

    Args:
        window_s: rate window.
        keep: how many recent latencies the percentiles use.
        clock: monotonic seconds (injectable for tests).
    """

    def __init__(self, window_s: float = 5.0, keep: int = 200, clock: Callable[[], float] = time.monotonic) -> None:
        self._lock = threading.Lock()
        self._clock = clock
        self._window_s = float(window_s)
        self._keep = int(keep)
        self.reset()

    def reset(self) -> None:
        with self._lock:
            self.received = 0
            self.processed = 0
            self.drops: Counter = Counter()
            self.lost_before_node = 0
            self.rejected: Counter = Counter()
            self.last_rejection = ""
            self._rejected_at_last_report = 0
            self._odd_at_last_report = 0
            self._in_times: deque = deque()
            self._out_times: deque = deque()
            self._latency_ms: deque = deque(maxlen=self._keep)
            self._inference_ms: deque = deque(maxlen=self._keep)
            self._overhead_ms: deque = deque(maxlen=self._keep)
            self._overhead_cpu_ms: deque = deque(maxlen=self._keep)

    # ---- updates (any thread) --------------------------------------------------------
    def frame_received(self) -> None:
        with self._lock:
            self.received += 1
            self._in_times.append(self._clock())

    @property
    def dropped(self) -> int:
        """Good frames not run, all reasons (:data:`DROP_REASONS`)."""
        with self._lock:
            return sum(self.drops.values())

    def frame_dropped(self, reason: str = "busy") -> None:
        if reason not in DROP_REASONS:
            raise ValueError(f"unknown drop reason {reason!r}; expected one of {DROP_REASONS}")
        with self._lock:
            self.drops[reason] += 1

    def messages_lost(self, count: int) -> None:
        """Images published that never reached the node's callback (not in ``frames_received``)."""
        with self._lock:
            self.lost_before_node += int(count)

    def accounted(self) -> bool:
        """True when no frame is in flight: every frame received was published, dropped or rejected."""
        with self._lock:
            return self.received == self.processed + sum(self.drops.values()) + sum(self.rejected.values())

    def frame_rejected(self, reason: str, message: str) -> None:
        with self._lock:
            self.rejected[reason] += 1
            self.last_rejection = f"[{reason}] {message}"

    def frame_published(self, latency_ms: float, inference_ms: float, overhead_ms: float,
                        overhead_cpu_ms: float = float("nan")) -> None:
        """One frame out: stamp -> publish latency, model time, node time beyond the model (wall, CPU)."""
        with self._lock:
            self.processed += 1
            self._out_times.append(self._clock())
            self._latency_ms.append(float(latency_ms))
            self._inference_ms.append(float(inference_ms))
            self._overhead_ms.append(float(overhead_ms))
            self._overhead_cpu_ms.append(float(overhead_cpu_ms))

    # ---- reading ---------------------------------------------------------------------
    def _rate(self, times: deque, now: float) -> float:
        while times and now - times[0] > self._window_s:
            times.popleft()
        if len(times) < 2:
            return 0.0
        span = now - times[0]
        return (len(times) - 1) / span if span > 0 else 0.0

    @staticmethod
    def _pct(values: deque, q: float) -> float:
        return float(np.percentile(np.asarray(values), q)) if values else float("nan")

    def snapshot(self, extra: dict | None = None) -> StatsSnapshot:
        """Everything for one diagnostics report; also decides its level and message."""
        now = self._clock()
        with self._lock:
            snap = StatsSnapshot()
            snap["input_rate_hz"] = round(self._rate(self._in_times, now), 2)
            snap["output_rate_hz"] = round(self._rate(self._out_times, now), 2)
            snap["frames_received"] = self.received
            snap["frames_published"] = self.processed
            total_rejected = sum(self.rejected.values())
            total_dropped = sum(self.drops.values())
            snap["frames_dropped"] = total_dropped + total_rejected
            snap["frames_in_flight"] = self.received - self.processed - total_dropped - total_rejected
            for reason in DROP_REASONS:
                snap[f"frames_dropped_{reason}"] = self.drops.get(reason, 0)
            snap["frames_rejected"] = total_rejected
            for reason in REASONS:
                snap[f"rejected_{reason}"] = self.rejected.get(reason, 0)
            snap["latency_p50_ms"] = round(self._pct(self._latency_ms, 50), 2)
            snap["latency_p95_ms"] = round(self._pct(self._latency_ms, 95), 2)
            snap["inference_p50_ms"] = round(self._pct(self._inference_ms, 50), 2)
            snap["inference_p95_ms"] = round(self._pct(self._inference_ms, 95), 2)
            snap["node_overhead_p50_ms"] = round(self._pct(self._overhead_ms, 50), 2)
            snap["node_overhead_p95_ms"] = round(self._pct(self._overhead_ms, 95), 2)
            snap["node_overhead_cpu_p50_ms"] = round(self._pct(self._overhead_cpu_ms, 50), 2)
            snap["node_overhead_cpu_p95_ms"] = round(self._pct(self._overhead_cpu_ms, 95), 2)
            snap["frames_lost_before_node"] = self.lost_before_node
            snap["latency_frames"] = len(self._latency_ms)
            snap["last_rejection"] = self.last_rejection
            new_rejections = total_rejected - self._rejected_at_last_report
            self._rejected_at_last_report = total_rejected
            odd = self.drops.get("stale", 0) + self.lost_before_node
            new_odd, self._odd_at_last_report = odd - self._odd_at_last_report, odd
            had_input = bool(self._in_times)
        snap.update(extra or {})
        if new_rejections:
            snap.level, snap.message = 1, f"{new_rejections} frame(s) rejected since the last report: {snap['last_rejection']}"
        elif new_odd:
            snap.level, snap.message = 1, (f"{new_odd} frame(s) out of order or lost before reaching the node "
                                           "since the last report")
        elif not had_input:
            snap.level, snap.message = 1, "no input frames"
        else:
            snap.level, snap.message = 0, "ok"
        return snap


def _fmt(value) -> str:
    if isinstance(value, float):
        return "nan" if value != value else f"{value:g}"
    return str(value)


def diagnostic_array(snap: StatsSnapshot, name: str, hardware_id: str, stamp,
                     extra_statuses: tuple = ()) -> object:
    """``diagnostic_msgs/DiagnosticArray`` with one status for ``snap`` stamped ``stamp``, plus one status per
    ``(name, level, message, values)`` of ``extra_statuses`` (the fusion status)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    def status(st_name, level, message, values):
        return DiagnosticStatus(level=bytes([level]), name=st_name, message=message, hardware_id=hardware_id,
                                values=[KeyValue(key=str(k), value=_fmt(v)) for k, v in values.items()])

    statuses = [status(name, snap.level, snap.message, snap)]
    statuses += [status(*extra) for extra in extra_statuses]
    array = DiagnosticArray(status=statuses)
    array.header.stamp = stamp
    return array
