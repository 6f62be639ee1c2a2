"""Argument types shared by the sub-commands."""

from __future__ import annotations

import argparse

__all__ = ["size_wh"]


def size_wh(text: str) -> tuple[int, int]:
    """argparse type for ``WxH`` (e.g. ``704x192``) -> ``(W, H)`` positive ints."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
        if w > 0 and h > 0:
            return w, h
    except ValueError:
        pass
    raise argparse.ArgumentTypeError(f"expected WxH (e.g. 704x192), got {text!r}")
