"""A small reader of the MessagePack format (msgpack.org spec), for ``metadata_ortho.bin``.

The KITTI-360 BEV release stores its per-image metadata with umsgpack, which is not a dependency
of this project; the format is short enough to read directly. Read-only, no extension types
(they decode to ``(type, bytes)``).
"""

from __future__ import annotations

import struct

from skyeye_core.errors import InputError

__all__ = ["unpackb"]

_FIXED = {0xCA: ">f", 0xCB: ">d", 0xCC: ">B", 0xCD: ">H", 0xCE: ">I", 0xCF: ">Q",
          0xD0: ">b", 0xD1: ">h", 0xD2: ">i", 0xD3: ">q"}
_LEN = {1: ">B", 2: ">H", 4: ">I"}


class _Reader:
    def __init__(self, data: bytes, where: str) -> None:
        self.data = memoryview(data)
        self.pos = 0
        self.where = where

    def take(self, n: int) -> memoryview:
        if self.pos + n > len(self.data):
            raise InputError(f"{self.where}: MessagePack data ends early at byte {self.pos}; expected {n} more bytes")
        out = self.data[self.pos:self.pos + n]
        self.pos += n
        return out

    def num(self, fmt: str):
        return struct.unpack(fmt, self.take(struct.calcsize(fmt)))[0]

    def length(self, size: int) -> int:
        return self.num(_LEN[size])

    def str_(self, n: int) -> str:
        return bytes(self.take(n)).decode("utf-8", errors="replace")

    def value(self):  # noqa: C901 - one branch per format family
        b = self.take(1)[0]
        if b <= 0x7F:
            return b
        if b >= 0xE0:
            return b - 0x100
        if 0x80 <= b <= 0x8F:
            return self.map_(b & 0x0F)
        if 0x90 <= b <= 0x9F:
            return [self.value() for _ in range(b & 0x0F)]
        if 0xA0 <= b <= 0xBF:
            return self.str_(b & 0x1F)
        if b == 0xC0:
            return None
        if b in (0xC2, 0xC3):
            return b == 0xC3
        if b in _FIXED:
            return self.num(_FIXED[b])
        if b in (0xC4, 0xC5, 0xC6):
            return bytes(self.take(self.length({0xC4: 1, 0xC5: 2, 0xC6: 4}[b])))
        if b in (0xD9, 0xDA, 0xDB):
            return self.str_(self.length({0xD9: 1, 0xDA: 2, 0xDB: 4}[b]))
        if b in (0xDC, 0xDD):
            return [self.value() for _ in range(self.length(2 if b == 0xDC else 4))]
        if b in (0xDE, 0xDF):
            return self.map_(self.length(2 if b == 0xDE else 4))
        if 0xD4 <= b <= 0xD8:
            n = 1 << (b - 0xD4)
            t = self.num(">b")
            return (t, bytes(self.take(n)))
        if b in (0xC7, 0xC8, 0xC9):
            n = self.length({0xC7: 1, 0xC8: 2, 0xC9: 4}[b])
            t = self.num(">b")
            return (t, bytes(self.take(n)))
        raise InputError(f"{self.where}: byte 0x{b:02x} at {self.pos - 1} is not a MessagePack type")

    def map_(self, n: int) -> dict:
        out = {}
        for _ in range(n):
            k = self.value()
            out[k if not isinstance(k, list) else tuple(k)] = self.value()
        return out


def unpackb(data: bytes, where: str = "MessagePack data"):
    """Decode one MessagePack object from ``data`` (InputError naming ``where`` when malformed)."""
    return _Reader(bytes(data), where).value()
