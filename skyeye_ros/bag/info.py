"""``bag_info``: what a bag holds (the library function behind ``skyeye info``).

One pass over the raw messages (no deserialisation except the first and last message of each
topic), so it is cheap even for long bags. Stamps and rates come from ``header.stamp`` where the
message type has a header (for TFMessage, the first transform's), else from the bag's log time
(``stamp_source`` says which). A rate over fewer than two distinct stamps or a span shorter than
:data:`MIN_RATE_SPAN_NS` means nothing (a burst written at once) and is reported as None.

A single damaged MCAP bag is read as far as it is intact (the salvage reader ``skyeye extract``
uses, ``damage`` says where it stops); topics whose definition rosbags cannot parse are listed
under ``unreadable_topics`` with rosbags' message, and the other topics are read.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from skyeye_core.errors import InputError

from .reader import BagReader, header_stamp_ns
from .salvage import open_bag
from .topics import TopicMap, load_topic_map

__all__ = ["bag_info", "topic_rate_hz", "MIN_RATE_SPAN_NS"]

MIN_RATE_SPAN_NS = 1_000_000  # 1 ms


def topic_rate_hz(count: int, first_ns: int, last_ns: int) -> float | None:
    """``(count - 1) / span`` in Hz; None for fewer than 2 messages or a span under 1 ms."""
    span_ns = int(last_ns) - int(first_ns)
    if count < 2 or span_ns < MIN_RATE_SPAN_NS:
        return None
    return (count - 1) / (span_ns / 1e9)


def _stamp(reader: BagReader, topic: str, msgtype: str, raw: bytes, log_ns: int) -> tuple[int, str, object]:
    try:
        msg = reader.deserialize(raw, msgtype, topic)
    except InputError:  # a type the bag does not define and the typestore lacks: log time only
        return log_ns, "log", None
    if getattr(msg, "header", None) is not None:
        return header_stamp_ns(msg), "header", msg
    transforms = getattr(msg, "transforms", None)  # tf2_msgs/TFMessage: the first transform's stamp
    if transforms:
        return header_stamp_ns(transforms[0]), "header", msg
    return log_ns, "log", msg


def _image_summary(reader: BagReader, topic: str, msgtype: str, msg) -> dict:
    if msgtype == "sensor_msgs/msg/CompressedImage":
        from ..convert import compressed_to_numpy

        try:
            arr = compressed_to_numpy(msg)
        except InputError as exc:
            raise InputError(f"topic {topic}: {exc}") from None
        return {"topic": topic, "width": int(arr.shape[1]), "height": int(arr.shape[0]), "encoding": str(msg.format)}
    return {"topic": topic, "width": int(msg.width), "height": int(msg.height), "encoding": str(msg.encoding)}


def bag_info(paths: str | Path | Sequence[str | Path], topic_map: TopicMap | str | Path | None = None) -> dict:
    """Summary of one or more bags (read as one stream).

    Args:
        paths: bag path(s) as accepted by :class:`BagReader`.
        topic_map: a TopicMap, a YAML path, or None for the default map.
    Returns:
        ``{"bags": [str], "topics": {name: {"type", "count", "rate_hz", "first_stamp_ns",
        "last_stamp_ns", "stamp_source"}}, "roles": {role: topic or None}, "duration_s",
        "start_ns", "end_ns", "message_count", "image": {"topic", "width", "height", "encoding"} or None}``.
        ``rate_hz`` is ``(count - 1) / (last - first)`` seconds, None with fewer than 2 distinct
        stamps or a span under 1 ms. Also ``"unreadable_topics": {name: {"type", "count",
        "reason"}}`` and ``"damage"`` (None, or where a damaged MCAP file stops being readable).
    Raises:
        InputError: a path that is not a bag, a damaged bag, a bad topic map file.
    """
    if not isinstance(topic_map, TopicMap):
        topic_map = load_topic_map(topic_map)
    if isinstance(paths, (str, Path)):
        paths = [paths]
    if len(paths) == 1:
        with open_bag(paths[0]) as (reader, damage):
            return _summary(reader, topic_map, damage)
    with BagReader(paths) as reader:
        return _summary(reader, topic_map, None)


def _summary(reader, topic_map: TopicMap, damage: str | None) -> dict:
    """The :func:`bag_info` mapping of an open BagReader or SalvageReader."""
    first: dict[str, tuple[int, bytes]] = {}
    last: dict[str, tuple[int, bytes]] = {}
    for topic, _, log_ns, raw in reader.raw_messages():
        if topic not in first:
            first[topic] = (log_ns, raw)
        last[topic] = (log_ns, raw)
    topics: dict[str, dict] = {}
    first_msgs: dict[str, object] = {}
    for name, info in reader.topics.items():
        entry = {"type": info.msgtype, "count": int(info.count), "rate_hz": None,
                 "first_stamp_ns": None, "last_stamp_ns": None, "stamp_source": None}
        if name in first:
            t0, src, msg0 = _stamp(reader, name, info.msgtype, first[name][1], first[name][0])
            t1, _, _ = _stamp(reader, name, info.msgtype, last[name][1], last[name][0])
            first_msgs[name] = msg0
            entry.update(first_stamp_ns=int(t0), last_stamp_ns=int(t1), stamp_source=src)
            entry["rate_hz"] = topic_rate_hz(info.count, t0, t1)
        topics[name] = entry
    roles = topic_map.present_roles(reader.topics)
    image = None
    for role in ("image", "image_compressed"):
        t = roles.get(role)
        if t and t in first_msgs:
            image = _image_summary(reader, t, reader.topics[t].msgtype, first_msgs[t])
            break
    return {
        "bags": [str(p) for p in reader.paths],
        "topics": topics,
        "roles": roles,
        "duration_s": reader.duration_s,
        "start_ns": reader.start_ns,
        "end_ns": reader.end_ns,
        "message_count": reader.message_count,
        "image": image,
        "unreadable_topics": {name: {"type": s.msgtype, "count": int(s.count), "reason": s.reason}
                              for name, s in reader.skipped_topics.items()},
        "damage": damage,
    }
