"""Reading and writing message byte fields for rclpy and rosbags objects alike."""

from __future__ import annotations

import numpy as np

__all__: list[str] = []


def _bytes_view(data, dtype=np.uint8) -> np.ndarray:
    """1-D view of a message byte field (bytes, bytearray, array.array, ndarray or list)."""
    if isinstance(data, np.ndarray):
        return data.reshape(-1).view(dtype) if data.dtype.itemsize == 1 else data.astype(dtype)
    try:
        return np.frombuffer(memoryview(data).cast("B"), dtype=dtype)
    except TypeError:
        return np.asarray(data, dtype=dtype)


def _assign_bytes(msg, name: str, data: bytes, dtype=np.uint8) -> None:
    """Set a byte field: bytes for rclpy, a numpy array where the object holds one (rosbags)."""
    if isinstance(getattr(msg, name, None), np.ndarray):
        setattr(msg, name, np.frombuffer(data, dtype=dtype).copy())
    else:
        setattr(msg, name, data)

