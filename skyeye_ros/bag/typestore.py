"""The one rosbags typestore the project uses: ROS 2 Jazzy (cached).

``Stores.LATEST`` is Kilted in rosbags 0.11.9, so Jazzy is named explicitly.
"""

from __future__ import annotations

from functools import lru_cache

__all__ = ["typestore"]


@lru_cache(maxsize=1)
def typestore():
    """The rosbags ``Stores.ROS2_JAZZY`` typestore (built once per process)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)
