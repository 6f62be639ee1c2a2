"""Order of the incoming images: out-of-order stamps and gaps in the publication sequence (plain Python, no rclpy).

:class:`StampOrder` decides, per image stamp, whether the frame goes on (``"ok"``), is dropped as out of order
(``"stale"``: stamped before the newest frame already accepted; a resend of the same stamp is fine), or whether the
camera's clock went back for good (``"restart"``: :data:`STALE_RESTART_FRAMES` older stamps in a row, e.g. a
restarted driver or a looped bag; the frame goes on and the order starts over from it).

:class:`SequenceGaps` counts the images a publisher sent that never reached the subscription callback, from the
``publication_sequence_number`` rclpy passes with each message (lost in transport, or overwritten in the DDS
history while the executor was held up).
"""

from __future__ import annotations

__all__ = ["STALE_RESTART_FRAMES", "StampOrder", "SequenceGaps"]

STALE_RESTART_FRAMES = 3


class StampOrder:
    """Newest accepted stamp and the run of older stamps after it (one thread: the executor's)."""

    def __init__(self, restart_frames: int = STALE_RESTART_FRAMES) -> None:
        self._restart = int(restart_frames)
        self.reset()

    def reset(self) -> None:
        self.newest_ns: int | None = None
        self.run = 0

    def check(self, stamp_ns: int) -> str:
        """``"ok"``, ``"stale"`` or ``"restart"`` for an image stamped ``stamp_ns`` (see the module docstring)."""
        if self.newest_ns is not None and stamp_ns < self.newest_ns:
            self.run += 1
            if self.run < self._restart:
                return "stale"
            verdict = "restart"
        else:
            verdict = "ok"
        self.newest_ns, self.run = int(stamp_ns), 0
        return verdict


class SequenceGaps:
    """Publication sequence numbers of one topic -> how many messages were skipped."""

    def __init__(self) -> None:
        self.last: int | None = None

    def reset(self) -> None:
        self.last = None

    def missed(self, seq) -> int:
        """Messages between the previous number and ``seq`` that never arrived (0 for the first, for a number that
        did not grow, e.g. a restarted publisher, and for ``None``/0/the unsupported marker)."""
        if not seq or seq >= 2**63:
            return 0
        last, self.last = self.last, int(seq)
        return int(seq) - last - 1 if last is not None and seq > last + 1 else 0
