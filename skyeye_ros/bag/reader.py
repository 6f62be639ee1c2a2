"""Read rosbag2 (MCAP or sqlite3, directory or bare file) and ROS 1 bags with rosbags.

Messages are deserialised with the definitions embedded in the bag; the Jazzy typestore is the
fallback for bags without them (Humble-era sqlite3). ``log_ns`` is the bag's receive time: use
:func:`header_stamp_ns` for the acquisition time (DESIGN.md section 4).

A bag with a topic whose embedded definition rosbags cannot parse (for example the service-event
topics of newer rosbag2 recordings, which store the raw ``.srv`` text) is opened without those
topics: :attr:`BagReader.skipped_topics` names each with rosbags' message. Only when no topic
parses does opening fail, with an error naming the file and rosbags' message.
"""

from __future__ import annotations

import heapq
import re
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import NamedTuple

from skyeye_core.errors import InputError

from ..convert import stamp_to_ns
from .typestore import typestore

__all__ = ["BagReader", "TopicInfo", "SkippedTopic", "header_stamp_ns", "resolve_bag_path"]

_EXPECTED = "expected a rosbag2 directory (with metadata.yaml), a .mcap/.db3 file or a ROS 1 .bag"


class TopicInfo(NamedTuple):
    """One topic over all opened bags: message type name (``pkg/msg/Name``) and message count."""

    msgtype: str
    count: int


class SkippedTopic(NamedTuple):
    """A topic left out because rosbags cannot parse its embedded definition (``reason``: its message)."""

    msgtype: str
    count: int
    reason: str


def header_stamp_ns(msg) -> int:
    """``msg.header.stamp`` in integer nanoseconds (rclpy or rosbags message)."""
    hdr = getattr(msg, "header", None)
    if hdr is None:
        name = getattr(msg, "__msgtype__", type(msg).__name__)
        raise InputError(f"message of type {name} has no header; expected a message with header.stamp")
    return stamp_to_ns(hdr.stamp)


def resolve_bag_path(path: str | Path) -> Path:
    """The path rosbags should open for ``path``; InputError when it is not a bag.

    A directory must hold ``metadata.yaml``, or exactly one ``.mcap``/``.db3`` file (read bare).
    """
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: no such file or directory; {_EXPECTED}")
    if p.is_dir():
        if (p / "metadata.yaml").is_file():
            return p
        files = sorted(list(p.glob("*.mcap")) + list(p.glob("*.db3")))
        if len(files) == 1:
            return files[0]
        raise InputError(f"{p}: directory is not a rosbag2 bag (no metadata.yaml); {_EXPECTED}")
    if p.suffix in (".mcap", ".db3", ".bag"):
        return p
    raise InputError(f"{p}: not a bag file (suffix {p.suffix or 'none'!r}); {_EXPECTED}")


def _one_line(err: BaseException, limit: int = 240) -> str:
    """``err``'s whole message folded onto one line (rosbags' messages span several), shortened."""
    text = re.sub(r"={4,}", "===", " ".join(str(err).replace("\\n", " ").split())) or type(err).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _open_error(path: Path, err: BaseException) -> InputError:
    return InputError(f"{path}: not a readable bag (rosbags: {_one_line(err)}); {_EXPECTED}")


def _connection_types(conn) -> dict:
    """The message types an embedded definition declares (raises what rosbags' parser raises)."""
    from rosbags.interfaces import MessageDefinitionFormat
    from rosbags.typesys import get_types_from_idl, get_types_from_msg

    fmt, text = conn.msgdef.format, conn.msgdef.data
    if fmt == MessageDefinitionFormat.MSG:
        return get_types_from_msg(text, conn.msgtype)
    if fmt == MessageDefinitionFormat.IDL:
        sep = "=" * 80 + "\n"
        parts = [p.split("\n", 1)[1] for p in text.split(sep)[1:]] if text.startswith(f"{sep}IDL: ") else [text]
        types: dict = {}
        for idl in parts:
            types.update(get_types_from_idl(idl))
        return types
    return {}


def _lenient_reader_class():
    """An AnyReader that leaves out the connections whose definition does not parse."""
    from rosbags.highlevel import AnyReader
    from rosbags.interfaces import MessageDefinitionFormat
    from rosbags.typesys import Stores, get_typestore

    class LenientAnyReader(AnyReader):
        skipped: dict[str, SkippedTopic]

        def _open(self) -> None:
            for reader in self.readers:
                self.stack.enter_context(reader)
            self.skipped = {}
            types: dict = {}
            kept = []
            for conn in (c for r in self.readers for c in r.connections):
                try:
                    types.update(_connection_types(conn))
                except Exception as err:  # rosbags' parser raises TypesysError and assorted others
                    old = self.skipped.get(conn.topic)
                    n = int(conn.msgcount) + (old.count if old else 0)
                    self.skipped[conn.topic] = SkippedTopic(conn.msgtype, n, old.reason if old else _one_line(err))
                    continue
                kept.append(conn)
            if not any(c.msgdef.format != MessageDefinitionFormat.NONE for c in kept) and self.default_typestore:
                types.update(self.default_typestore.fielddefs)
            store = get_typestore(Stores.EMPTY)
            store.register(types)
            self.connections = kept
            self.typestore = store

    return LenientAnyReader


class StreamSummary:
    """``duration_s`` and ``message_count`` of a reader with ``start_ns``, ``end_ns`` and ``topics``."""

    @property
    def duration_s(self) -> float:
        """``(end_ns - start_ns) / 1e9`` seconds."""
        return (self.end_ns - self.start_ns) / 1e9

    @property
    def message_count(self) -> int:
        """Messages over all topics."""
        return sum(t.count for t in self.topics.values())


class BagReader(StreamSummary):
    """Context manager over one or more bags read as one time-ordered stream.

    Args:
        paths: a bag path or a list of them: rosbag2 directories and/or bare ``.mcap``/``.db3``
            files, or ROS 1 ``.bag`` files (ROS 1 and ROS 2 bags cannot be mixed).

    Attributes (while open): ``topics`` dict[name, TopicInfo], ``start_ns``, ``end_ns``,
    ``duration_s``, ``paths``, ``skipped_topics`` dict[name, SkippedTopic] (topics whose
    definition rosbags cannot parse; empty for an ordinary bag).
    """

    def __init__(self, paths: str | Path | Sequence[str | Path]) -> None:
        if isinstance(paths, (str, Path)):
            paths = [paths]
        if not paths:
            raise InputError(f"no bag given; {_EXPECTED}")
        self.paths = [Path(p) for p in paths]
        self._resolved = [resolve_bag_path(p) for p in self.paths]
        kinds = {r.suffix == ".bag" for r in self._resolved}
        if len(kinds) > 1:
            raise InputError(f"{', '.join(map(str, self.paths))}: cannot mix ROS 1 .bag files with rosbag2 bags")
        self._any = None
        self._owner_path: dict[int, Path] = {}
        self._topic_infos: dict[str, TopicInfo] = {}
        self.skipped_topics: dict[str, SkippedTopic] = {}

    # ---- open / close -----------------------------------------------------------------
    def __enter__(self) -> BagReader:
        from rosbags.highlevel import AnyReader

        try:
            self._any = AnyReader(self._resolved, default_typestore=typestore())
            self._any.open()
        except Exception as err:  # rosbags raises several unrelated types (AnyReaderError, OSError, ...)
            self._any = None
            if not self._open_lenient():
                raise _open_error(self._culprit(err), err) from None
        self._owner_path = {id(r): p for r, p in zip(self._any.readers, self.paths)}
        try:
            self._topic_infos = self._topics()
        except BaseException:
            self.close()
            raise
        return self

    def _open_lenient(self) -> bool:
        """Open leaving out topics whose definition does not parse; False when that does not help."""
        try:
            any_ = _lenient_reader_class()(self._resolved, default_typestore=typestore())
            any_.open()
        except Exception:
            return False
        if not any_.skipped or not any_.connections:
            any_.close()
            return False
        self._any = any_
        self.skipped_topics = dict(sorted(any_.skipped.items()))
        return True

    def _culprit(self, err: BaseException) -> Path:
        """The path that fails to open alone (for the error message)."""
        if len(self._resolved) == 1:
            return self.paths[0]
        from rosbags.highlevel import AnyReader

        for p, r in zip(self.paths, self._resolved):
            try:
                with AnyReader([r], default_typestore=typestore()):
                    pass
            except Exception:
                return p
        return Path(", ".join(map(str, self.paths)))

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self._any is not None:
            any_, self._any = self._any, None
            any_.close()

    def _check_open(self):
        if self._any is None:
            raise RuntimeError("BagReader: use it as a context manager (with BagReader(paths) as bag: ...)")
        return self._any

    # ---- summary ----------------------------------------------------------------------
    def _topics(self) -> dict[str, TopicInfo]:
        types: dict[str, set[str]] = {}
        counts: dict[str, int] = {}
        for c in self._any.connections:
            types.setdefault(c.topic, set()).add(c.msgtype)
            counts[c.topic] = counts.get(c.topic, 0) + int(c.msgcount)
        out = {}
        for name in sorted(types):
            if len(types[name]) > 1:
                raise InputError(f"topic {name} has several message types {sorted(types[name])} in {self._names()}")
            out[name] = TopicInfo(types[name].pop(), counts[name])
        return out

    @property
    def topics(self) -> dict[str, TopicInfo]:
        """``{topic: TopicInfo(msgtype, count)}`` over all opened bags, sorted by name."""
        self._check_open()
        return self._topic_infos

    def _names(self) -> str:
        return ", ".join(map(str, self.paths))

    @property
    def start_ns(self) -> int:
        """Log time of the earliest message (0 for an empty bag)."""
        return int(self._check_open().start_time) if self.message_count else 0

    @property
    def end_ns(self) -> int:
        """Log time just after the latest message, as rosbags reports it (0 for an empty bag)."""
        return int(self._check_open().end_time) if self.message_count else 0

    def require_topics(self, topics: Iterable[str]) -> None:
        """InputError naming the first topic the bags lack, with the topics present."""
        self._check_open()
        for t in topics:
            if t not in self.topics:
                present = ", ".join(self.topics) or "(none)"
                raise InputError(f"topic {t} not in bag {self._names()}; topics present: {present}")

    # ---- messages ---------------------------------------------------------------------
    def deserialize(self, raw: bytes, msgtype: str, topic: str = "?"):
        """Message object of ``raw`` bytes (CDR for rosbag2, ROS 1 serialisation for .bag)."""
        try:
            return self._check_open().deserialize(raw, msgtype)
        except Exception as err:
            raise InputError(f"{self._names()}: topic {topic}: cannot deserialise {msgtype} ({err})") from None

    def raw_messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None,
                     stop_ns: int | None = None) -> Iterator[tuple[str, str, int, bytes]]:
        """``(topic, msgtype, log_ns, raw bytes)`` in log order; ``start_ns`` inclusive, ``stop_ns`` exclusive.

        A damaged file raises InputError naming it after the messages read before the damage.
        """
        any_ = self._check_open()
        wanted = None
        if topics is not None:
            wanted = list(topics)
            self.require_topics(wanted)
        conns = [c for c in any_.connections if wanted is None or c.topic in wanted]
        wanted_ids = {id(c) for c in conns}
        gens = []
        for reader in any_.readers:
            own = [c for c in reader.connections if id(c) in wanted_ids]
            if own:
                gens.append(self._guarded(reader, own, start_ns, stop_ns))
        for conn, log_ns, raw in heapq.merge(*gens, key=lambda x: x[1]):
            yield conn.topic, conn.msgtype, int(log_ns), raw

    def _guarded(self, reader, conns, start_ns, stop_ns):
        path = self._owner_path.get(id(reader), Path("?"))
        n = 0
        try:
            for item in reader.messages(connections=conns, start=start_ns, stop=stop_ns):
                n += 1
                yield item
        except Exception as err:
            msg = str(err).splitlines()[0] if str(err) else type(err).__name__
            raise InputError(f"{path}: bag is damaged after {n} readable messages ({msg})") from None

    def messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None,
                 stop_ns: int | None = None) -> Iterator[tuple[str, str, int, object]]:
        """``(topic, msgtype, log_ns, msg)`` in log order (messages deserialised; see :meth:`raw_messages`)."""
        for topic, msgtype, log_ns, raw in self.raw_messages(topics, start_ns, stop_ns):
            yield topic, msgtype, log_ns, self.deserialize(raw, msgtype, topic)
