"""Read what a damaged MCAP file still holds (a recording killed mid-write, a truncated copy).

rosbags refuses an MCAP file without its footer/summary. :class:`SalvageReader` scans the
records from the start instead (schemas, channels, chunks, messages) and stops at the first
damage: a truncated record, a chunk that does not decompress or fails its CRC. Everything
before the damage is served, with the interface of :class:`skyeye_ros.bag.BagReader` that
``skyeye info`` and ``skyeye extract`` use (``topics``, ``raw_messages``, ``deserialize``,
``start_ns``, ``end_ns``, ``duration_s``, ``message_count``, ``paths``, ``skipped_topics``).
:func:`open_bag` opens a bag either way.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator
from contextlib import contextmanager
from io import BytesIO
from pathlib import Path

from skyeye_core.errors import InputError

from .reader import BagReader, StreamSummary, TopicInfo
from .typestore import typestore

__all__ = ["MCAP_MAGIC", "SalvageReader", "mcap_files", "is_salvageable", "open_bag"]

MCAP_MAGIC = b"\x89MCAP0\r\n"
_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK, _OP_FOOTER, _OP_DATA_END = 0x03, 0x04, 0x05, 0x06, 0x02, 0x0F


class _Damage(Exception):
    pass


def mcap_files(path: str | Path) -> list[Path]:
    """The ``.mcap`` files of a bag path (a directory's files in name order, or the file itself)."""
    p = Path(path)
    if p.is_dir():
        return sorted(p.glob("*.mcap"))
    return [p] if p.suffix == ".mcap" else []


def is_salvageable(path: str | Path) -> bool:
    """True when the bag is MCAP and every file at least starts with the MCAP magic."""
    files = mcap_files(path)
    try:
        return bool(files) and all(f.open("rb").read(8) == MCAP_MAGIC for f in files)
    except OSError:
        return False


def _decompress(data: bytes, compression: str) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        try:
            from compression import zstd  # Python >= 3.14
        except ImportError:
            from backports import zstd
        return zstd.decompress(data)
    if compression == "lz4":
        from lz4.frame import decompress

        return decompress(data)
    raise _Damage(f"unsupported chunk compression {compression!r}")


class _Buf:
    """Bounded reads that raise :class:`_Damage` instead of returning short data."""

    def __init__(self, f):
        self.f = f

    def read(self, n: int) -> bytes:
        b = self.f.read(n)
        if len(b) != n:
            raise _Damage(f"truncated record (wanted {n} bytes, got {len(b)})")
        return b

    def u8(self) -> int | None:
        b = self.f.read(1)
        return b[0] if b else None

    def u16(self) -> int:
        return struct.unpack("<H", self.read(2))[0]

    def u32(self) -> int:
        return struct.unpack("<I", self.read(4))[0]

    def u64(self) -> int:
        return struct.unpack("<Q", self.read(8))[0]

    def string(self) -> str:
        return self.read(self.u32()).decode("utf-8", errors="replace")


class SalvageReader(StreamSummary):
    """Linear scan of the MCAP file(s) of one bag, up to the first damage.

    Messages stream in file order (time order for rosbag2 recordings); nothing is held in
    memory beyond one chunk.

    Attributes:
        topics: ``{name: TopicInfo(msgtype, count)}`` of the readable part.
        damage: one line describing where reading stopped, or None when the scan reached the end.
        start_ns, end_ns: log time of the first and just after the last readable message (0 if none).
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.paths = [self.path]
        self.skipped_topics: dict = {}  # the salvage scan reads every channel
        self.files = mcap_files(path)
        if not self.files:
            raise InputError(f"{path}: no .mcap file to salvage")
        self.damage: str | None = None
        counts: dict[str, list] = {}
        lo, hi = None, None
        for topic, msgtype, log_ns, _ in self._scan():
            counts.setdefault(topic, [msgtype, 0])[1] += 1
            lo = log_ns if lo is None else min(lo, log_ns)
            hi = log_ns if hi is None else max(hi, log_ns)
        self.topics = {t: TopicInfo(mt, n) for t, (mt, n) in sorted(counts.items())}
        self.start_ns = int(lo) if lo is not None else 0
        self.end_ns = int(hi) + 1 if hi is not None else 0

    def __enter__(self) -> SalvageReader:
        return self

    def __exit__(self, *exc) -> None:
        pass

    def close(self) -> None:
        pass

    def _records(self, buf: _Buf, fi: int, schemas: dict, channels: dict, top: bool):
        while True:
            op = buf.u8()
            if op is None:
                if top:
                    raise _Damage("file ends without a footer")
                return
            length = buf.u64()
            if length > 1 << 34:
                raise _Damage(f"implausible record length {length}")
            body = _Buf(BytesIO(buf.read(length)))
            if op == _OP_SCHEMA:
                sid = body.u16()
                schemas[sid] = body.string()
            elif op == _OP_CHANNEL:
                cid, sid = body.u16(), body.u16()
                channels[cid] = (body.string(), schemas.get(sid, ""))
            elif op == _OP_MESSAGE:
                cid = body.u16()
                body.u32()
                log_ns = body.u64()
                body.u64()
                if cid not in channels:
                    raise _Damage(f"message on unknown channel {cid}")
                yield channels[cid][0], channels[cid][1], log_ns, body.f.read()
            elif op == _OP_CHUNK and top:
                body.u64(), body.u64()
                size, crc = body.u64(), body.u32()
                compression = body.string()
                comp = body.read(body.u64())
                try:
                    raw = _decompress(comp, compression)
                except _Damage:
                    raise
                except Exception as exc:
                    raise _Damage(f"chunk does not decompress ({exc})") from None
                if len(raw) != size or (crc and zlib.crc32(raw) != crc):
                    raise _Damage("chunk fails its size/CRC check")
                # a chunk is served only when it parses completely
                yield from list(self._records(_Buf(BytesIO(raw)), fi, schemas, channels, top=False))
            elif op in (_OP_DATA_END, _OP_FOOTER) and top:
                return  # the summary section follows: nothing more to read

    def _scan(self):
        n = 0
        for fi, f in enumerate(self.files):
            with open(f, "rb") as fh:
                try:
                    if fh.read(8) != MCAP_MAGIC:
                        raise _Damage("bad MCAP magic")
                    for item in self._records(_Buf(fh), fi, {}, {}, top=True):
                        n += 1
                        yield item
                except _Damage as exc:
                    self.damage = f"{f}: damaged at byte {fh.tell()} ({exc}); {n} messages readable before it"
                    return

    def raw_messages(self, topics=None, start_ns=None, stop_ns=None) -> Iterator[tuple[str, str, int, bytes]]:
        """``(topic, msgtype, log_ns, raw)`` of the readable messages, in file order."""
        wanted = None if topics is None else set(topics)
        for topic, msgtype, log_ns, raw in self._scan():
            if wanted is not None and topic not in wanted:
                continue
            if (start_ns is not None and log_ns < start_ns) or (stop_ns is not None and log_ns >= stop_ns):
                continue
            yield topic, msgtype, log_ns, raw

    def deserialize(self, raw: bytes, msgtype: str, topic: str = "?"):
        try:
            return typestore().deserialize_cdr(raw, msgtype)
        except Exception as exc:
            raise InputError(f"{self.path}: topic {topic}: cannot deserialise {msgtype} ({exc})") from None


@contextmanager
def open_bag(path: str | Path):
    """Context manager: an open :class:`BagReader` for ``path``, or a :class:`SalvageReader`
    when rosbags cannot open the (damaged) MCAP file. Yields ``(reader, damage)`` with
    ``damage`` None for an intact bag."""
    try:
        reader = BagReader([path]).__enter__()
    except InputError as exc:
        if not is_salvageable(path):
            raise
        sal = SalvageReader(path)
        if sal.damage is None:  # intact file: not damage that salvage can read around
            raise
        if not sal.topics:
            raise InputError(f"{exc}; salvage found no readable message") from None
        yield sal, sal.damage or str(exc)
        return
    try:
        yield reader, None
    finally:
        reader.close()
