"""Helpers shared by the replay tests (importable: pytest puts this directory on sys.path)."""

from __future__ import annotations

from pathlib import Path

BAG_WH = (352, 96)  # the lite input aspect (704x192), half size: the replay resizes and rescales K


def copy_bag(src: Path, dst: Path, drop: tuple[str, ...] = ()) -> Path:
    """``src`` rewritten to ``dst`` without the topics in ``drop`` (cheaper than simulating another drive)."""
    from skyeye_ros.bag import BagReader, BagWriter

    with BagReader(src) as r, BagWriter(dst) as w:
        for topic, info in r.topics.items():
            if topic not in drop:
                w.add_topic(topic, info.msgtype)
        for topic, _msgtype, log_ns, raw in r.raw_messages([t for t in r.topics if t not in drop]):
            w.write_raw(topic, raw, log_ns)
    return dst
