"""Write rosbag2 bags with rosbags: MCAP storage, zstd chunk compression, format version 9.

The bag is built inside a hidden temporary sibling directory and renamed into place only when
the ``with`` block exits cleanly, so an error never leaves a half-written bag at ``path``.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from skyeye_core.errors import InputError

from .typestore import typestore

__all__ = ["BagWriter", "TF_STATIC_QOS"]


def _qos_tf_static():
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    infinite = QosTime(sec=9223372036, nsec=854775807)  # RMW_DURATION_INFINITE as rosbag2 Jazzy writes it
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=1,
        reliability=QosReliability.RELIABLE,
        durability=QosDurability.TRANSIENT_LOCAL,
        deadline=infinite,
        lifespan=infinite,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=infinite,
        avoid_ros_namespace_conventions=False,
    )


TF_STATIC_QOS = "reliable, transient_local, keep_last 1"  # what /tf_static gets (documentation)


class BagWriter:
    """Context manager writing one rosbag2 directory.

    Example::

        with BagWriter(tmp_path / "drive", overwrite=False) as bag:
            bag.write("/camera/image_raw", MSGTYPE_IMAGE, image_msg(rgb, "rgb8", t_ns, "camera_optical_frame"), t_ns)

    Args:
        path: the bag directory to create (must not exist unless ``overwrite``).
        overwrite: replace an existing bag directory at ``path`` when the new one is complete.
        custom_data: optional ``{key: str}`` stored in metadata.yaml.
    """

    def __init__(self, path: str | Path, overwrite: bool = False, custom_data: dict[str, str] | None = None) -> None:
        self.path = Path(path)
        self.overwrite = bool(overwrite)
        self.custom_data = dict(custom_data or {})
        self._writer = None
        self._tmp_parent: Path | None = None
        self._conns: dict[str, object] = {}
        self.counts: dict[str, int] = {}

    # ---- context manager --------------------------------------------------------------
    def __enter__(self) -> BagWriter:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

        if self.path.exists() and not self.overwrite:
            raise InputError(f"{self.path}: bag output exists already; expected a new path (or overwrite=True)")
        parent = self.path.parent
        if not parent.is_dir():
            raise InputError(f"{self.path}: parent directory {parent} does not exist")
        self._tmp_parent = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", suffix=".partial", dir=parent))
        w = Writer(self._tmp_parent / self.path.name, version=9, storage_plugin=StoragePlugin.MCAP)
        w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        for k, v in self.custom_data.items():
            w.set_custom_data(str(k), str(v))
        try:
            w.open()
        except Exception:
            shutil.rmtree(self._tmp_parent, ignore_errors=True)
            raise
        self._writer = w
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        w, self._writer = self._writer, None
        tmp_parent, self._tmp_parent = self._tmp_parent, None
        try:
            if w is not None:
                w.close()
        except Exception:
            shutil.rmtree(tmp_parent, ignore_errors=True)
            if exc_type is None:
                raise
            return
        if exc_type is not None:
            shutil.rmtree(tmp_parent, ignore_errors=True)
            return
        self._commit(tmp_parent / self.path.name, tmp_parent)

    def _commit(self, built: Path, tmp_parent: Path) -> None:
        old = None
        if self.path.exists():
            if not self.overwrite:  # appeared while we were writing
                shutil.rmtree(tmp_parent, ignore_errors=True)
                raise InputError(f"{self.path}: bag output appeared while writing; not overwriting")
            old = tmp_parent / ".replaced"
            os.replace(self.path, old)
        os.replace(built, self.path)
        shutil.rmtree(tmp_parent, ignore_errors=True)

    # ---- writing ----------------------------------------------------------------------
    def add_topic(self, topic: str, msgtype: str):
        """Register ``topic`` with ``msgtype`` (done implicitly by :meth:`write`); returns the connection."""
        if self._writer is None:
            raise RuntimeError("BagWriter: use it as a context manager (with BagWriter(path) as bag: ...)")
        conn = self._conns.get(topic)
        if conn is not None:
            if conn.msgtype != msgtype:
                raise InputError(
                    f"topic {topic}: already written as {conn.msgtype}; expected the same type, got {msgtype}"
                )
            return conn
        ts = typestore()
        if msgtype not in ts.types:
            raise InputError(f"topic {topic}: message type {msgtype!r} is not in the Jazzy typestore")
        qos = [_qos_tf_static()] if topic == "/tf_static" else []
        conn = self._writer.add_connection(topic, msgtype, typestore=ts, offered_qos_profiles=qos)
        self._conns[topic] = conn
        self.counts[topic] = 0
        return conn

    def write(self, topic: str, msgtype: str, msg, stamp_ns: int) -> None:
        """Serialise ``msg`` (a rosbags message of ``msgtype``) to CDR and write it at log time ``stamp_ns``."""
        self.add_topic(topic, msgtype)
        self.write_raw(topic, typestore().serialize_cdr(msg, msgtype), stamp_ns)

    def write_raw(self, topic: str, raw: bytes, stamp_ns: int) -> None:
        """Write already-serialised CDR bytes on a topic registered with :meth:`add_topic`."""
        conn = self._conns[topic]
        self._writer.write(conn, int(stamp_ns), bytes(raw))
        self.counts[topic] += 1
