"""``geometry_msgs`` poses/transforms -> (4, 4) matrices; ``builtin_interfaces/Time`` <-> nanoseconds."""

from __future__ import annotations

import numpy as np

from skyeye_core.errors import InputError
from skyeye_core.geometry import make_T, quat_to_R

__all__ = ["pose_to_T", "transform_to_T", "stamp_to_ns", "ns_to_sec_nanosec"]


def _quat(q) -> np.ndarray:
    return np.array([q.x, q.y, q.z, q.w], dtype=np.float64)


def pose_to_T(pose) -> np.ndarray:
    """(4, 4) transform of a ``geometry_msgs/Pose`` (position + orientation)."""
    try:
        R = quat_to_R(_quat(pose.orientation))
    except ValueError as exc:
        raise InputError(f"Pose.orientation: {exc}") from None
    return make_T(R, [pose.position.x, pose.position.y, pose.position.z])


def transform_to_T(transform) -> np.ndarray:
    """(4, 4) ``T_parent_child`` of a ``geometry_msgs/Transform`` (translation + rotation)."""
    try:
        R = quat_to_R(_quat(transform.rotation))
    except ValueError as exc:
        raise InputError(f"Transform.rotation: {exc}") from None
    t = transform.translation
    return make_T(R, [t.x, t.y, t.z])


def stamp_to_ns(stamp) -> int:
    """Integer nanoseconds of a ``builtin_interfaces/Time``."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_sec_nanosec(stamp_ns: int) -> tuple[int, int]:
    """``(sec, nanosec)`` of integer nanoseconds (nanosec in [0, 1e9))."""
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    return int(sec), int(nsec)
