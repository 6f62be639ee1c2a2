"""Progress output for long stages: a tqdm bar on a terminal, plain lines in a log.

When stderr is not a terminal (``skyeye extract ... 2> log``, CI), a tqdm bar would fill the file
with carriage-return frames; :func:`progress` then returns a :class:`PlainProgress` that prints
one line ``desc: n/total unit (pct%), rate/s`` at most every ``interval_s`` seconds and a last
line on close. Both have the subset of the tqdm API the stages use: ``update(n)``, ``close()``,
``set_postfix(**kw)``, ``total``, ``n``, iteration and ``with``.

Usage::

    from skyeye_core.progress import progress

    with progress(total=len(items), desc="extract", unit="file", enabled=show) as bar:
        for item in items:
            ...
            bar.update(1)
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable, Iterator
from typing import Any, TextIO

__all__ = ["PlainProgress", "progress", "PLAIN_INTERVAL_S"]

PLAIN_INTERVAL_S = 5.0


class PlainProgress:
    """tqdm stand-in that writes a plain line every ``interval_s`` seconds (nothing when disabled)."""

    def __init__(self, iterable: Iterable | None = None, total: int | None = None, desc: str = "",
                 unit: str = "it", disable: bool = False, file: TextIO | None = None,
                 interval_s: float = PLAIN_INTERVAL_S, initial: int = 0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.iterable = iterable
        if total is None and iterable is not None and hasattr(iterable, "__len__"):
            total = len(iterable)  # type: ignore[arg-type]
        self.total = total
        self.desc, self.unit, self.disable = desc, unit, disable
        self.file = file if file is not None else sys.stderr
        self.interval_s = float(interval_s)
        self.n = int(initial)
        self._initial = int(initial)
        self._clock = clock
        self._t0 = self._last = clock()
        self._postfix = ""
        self._closed = False

    def __iter__(self) -> Iterator:
        if self.iterable is None:
            raise TypeError("PlainProgress: no iterable given")
        for item in self.iterable:
            yield item
            self.update(1)
        self.close()

    def __enter__(self) -> PlainProgress:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def line(self) -> str:
        """The status line, e.g. ``extract: 120/400 file (30%), 12.0 file/s``."""
        elapsed = max(self._clock() - self._t0, 1e-9)
        count = f"{self.n}/{self.total}" if self.total else f"{self.n}"
        pct = f" ({100.0 * self.n / self.total:.0f}%)" if self.total else ""
        rate = (self.n - self._initial) / elapsed
        post = f", {self._postfix}" if self._postfix else ""
        return f"{self.desc}: {count} {self.unit}{pct}, {rate:.1f} {self.unit}/s{post}"

    def _emit(self) -> None:
        print(self.line(), file=self.file, flush=True)

    def update(self, n: int = 1) -> None:
        self.n += int(n)
        if self.disable:
            return
        now = self._clock()
        if now - self._last >= self.interval_s:
            self._last = now
            self._emit()

    def set_postfix(self, **kw: Any) -> None:
        self._postfix = ", ".join(f"{k}={v}" for k, v in kw.items())

    def set_description(self, desc: str) -> None:
        self.desc = desc

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if not self.disable and self.n > self._initial:
            self._emit()


def progress(iterable: Iterable | None = None, total: int | None = None, desc: str = "", unit: str = "it",
             enabled: bool = True, leave: bool = True, file: TextIO | None = None, initial: int = 0) -> Any:
    """A tqdm bar when ``file`` (default stderr) is a terminal, else a :class:`PlainProgress`.

    ``enabled=False`` gives a silent object with the same API (counts still kept).
    """
    out = file if file is not None else sys.stderr
    isatty = getattr(out, "isatty", None)
    if callable(isatty) and isatty():
        from tqdm import tqdm

        return tqdm(iterable, total=total, desc=desc, unit=unit, disable=not enabled, leave=leave, file=out,
                    dynamic_ncols=True, initial=initial)
    return PlainProgress(iterable, total=total, desc=desc, unit=unit, disable=not enabled, file=out, initial=initial)
