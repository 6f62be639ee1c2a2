"""Scene splitting: a scene is a stretch of frames recorded without interruption.

A new scene starts at each new bag, where consecutive image stamps are further apart than a
threshold, and where the odometry has a gap between two frames. Windows never cross scenes
(:mod:`skyeye_core.data.windows`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["split_scenes"]


def split_scenes(
    stamps_ns: np.ndarray,
    bag_index: np.ndarray,
    image_gap_ns: int,
    odom_gaps_ns: dict[int, list[tuple[int, int]]] | None = None,
) -> np.ndarray:
    """Scene id of each frame.

    Args:
        stamps_ns: (M,) int64 frame stamps, sorted within each bag, bags in order.
        bag_index: (M,) int bag of each frame (non-decreasing).
        image_gap_ns: a step between consecutive frames larger than this starts a scene.
        odom_gaps_ns: per bag, (start_ns, end_ns) odometry gaps; a gap that overlaps the
            interval between two consecutive frames starts a scene at the later frame.
    Returns:
        (M,) int64 scene ids 0, 1, 2, ... in frame order.
    """
    s = np.asarray(stamps_ns, dtype=np.int64).reshape(-1)
    b = np.asarray(bag_index, dtype=np.int64).reshape(-1)
    if s.size != b.size:
        raise ValueError(f"split_scenes: {s.size} stamps but {b.size} bag indices")
    if s.size == 0:
        return np.zeros(0, dtype=np.int64)
    new = np.zeros(s.size, dtype=bool)
    new[0] = True
    new[1:] = (b[1:] != b[:-1]) | (np.diff(s) > int(image_gap_ns))
    for bag, gaps in (odom_gaps_ns or {}).items():
        for g0, g1 in gaps:
            # later frame i such that frame i-1 is before the gap end and frame i after its start
            later = (b[1:] == bag) & (b[:-1] == bag) & (s[:-1] < g1) & (s[1:] > g0)
            new[1:] |= later
    return (np.cumsum(new) - 1).astype(np.int64)
