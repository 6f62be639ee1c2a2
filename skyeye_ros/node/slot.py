"""One-slot latest buffer and the worker thread that drains it (plain Python, no rclpy).

The subscription callback :meth:`LatestSlot.put` s the newest frame, overwriting one that is
still waiting (that frame is *dropped as stale*: counted, never queued). The worker thread
:meth:`LatestSlot.take` s the newest frame, runs the model and publishes. So at most one frame
waits while the model runs and latency cannot pile up (ros-conventions.md section 3.5).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Generic, TypeVar

__all__ = ["LatestSlot", "Worker"]

T = TypeVar("T")


class LatestSlot(Generic[T]):
    """Thread-safe buffer holding at most one item (the newest)."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._item: T | None = None
        self._closed = False

    def put(self, item: T) -> bool:
        """Store ``item``; True when it replaced an item nobody had taken (a dropped frame)."""
        with self._cond:
            replaced = self._item is not None
            self._item = item
            self._cond.notify()
        return replaced

    def take(self, timeout_s: float) -> T | None:
        """The newest item (removing it), waiting up to ``timeout_s``; None on timeout or close."""
        with self._cond:
            if self._item is None and not self._closed:
                self._cond.wait_for(lambda: self._item is not None or self._closed, timeout=timeout_s)
            if self._closed:
                return None
            item, self._item = self._item, None
            return item

    def clear(self) -> bool:
        """Discard a waiting item; True if there was one."""
        with self._cond:
            had = self._item is not None
            self._item = None
            return had

    def close(self) -> None:
        """Wake every waiter; later :meth:`take` calls return None until :meth:`reopen`."""
        with self._cond:
            self._closed = True
            self._item = None
            self._cond.notify_all()

    def reopen(self) -> None:
        """Accept items again after :meth:`close`."""
        with self._cond:
            self._closed = False
            self._item = None

    @property
    def closed(self) -> bool:
        return self._closed


class Worker(Generic[T]):
    """A daemon thread calling ``handle(item)`` for each item taken from ``slot``.

    ``handle`` should catch its own errors; anything that escapes goes to ``on_error`` and the
    loop carries on with the next frame (the node never dies on a bad frame).
    """

    def __init__(
        self,
        slot: LatestSlot[T],
        handle: Callable[[T], None],
        on_error: Callable[[BaseException], None],
        name: str = "skyeye_bev_worker",
    ) -> None:
        self._slot = slot
        self._handle = handle
        self._on_error = on_error
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)

    def start(self) -> None:
        self._slot.reopen()
        self._thread.start()

    def stop(self, timeout_s: float = 5.0) -> bool:
        """Ask the thread to finish (after the frame in hand) and join it; True if it ended."""
        self._stop.set()
        self._slot.close()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout_s)
        return not self._thread.is_alive()

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    def _loop(self) -> None:
        while not self._stop.is_set():
            item = self._slot.take(timeout_s=0.5)
            if item is None:
                continue
            try:
                self._handle(item)
            except Exception as exc:  # noqa: BLE001 - the worker must survive any frame
                self._on_error(exc)
