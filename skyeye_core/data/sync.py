"""Time synchronisation of the recorded streams, pure numpy.

Stamps are integer nanoseconds from ``header.stamp`` (never the bag's receive time).

* :class:`PoseTrack`: odometry ``T_odom_base`` samples sorted by stamp; poses at any stamp
  inside the track are interpolated (linear translation, SLERP rotation via
  :func:`skyeye_core.geometry.interpolate_T`); stamps outside the track or inside a gap
  wider than ``max_gap_ns`` are *not covered* (never extrapolated).
* :func:`match_stamps`: one-to-one matching of e.g. FV labels to images by exact stamp, or
  nearest within a tolerance for recorders that re-stamp.
* :func:`clean_stamps`: sort a stream by stamp, dropping duplicates, and count what was wrong.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import interpolate_T, is_rigid, make_T, quat_to_R

__all__ = [
    "PoseTrack",
    "StampReport",
    "clean_stamps",
    "match_stamps",
    "pose_from_xyz_quat",
    "build_pose_track",
    "NOT_COVERED",
    "IN_GAP",
]

NOT_COVERED = "odometry does not cover the image stamp"
IN_GAP = "image stamp inside an odometry gap"


def pose_from_xyz_quat(xyz: np.ndarray, q_xyzw: np.ndarray) -> np.ndarray:
    """4x4 pose from a position (3,) and a unit quaternion (x, y, z, w).

    Raises ValueError for a non-finite position or a non-finite / non-unit quaternion
    (norm off by more than 1e-3, docs/conventions.md).
    """
    xyz = np.asarray(xyz, dtype=np.float64).reshape(3)
    if not np.all(np.isfinite(xyz)):
        raise ValueError(f"position {xyz.tolist()} is not finite")
    return make_T(quat_to_R(q_xyzw), xyz)


@dataclass(frozen=True)
class StampReport:
    """What :func:`clean_stamps` found: counts of duplicate and out-of-order stamps."""

    duplicates: int = 0
    out_of_order: int = 0


def clean_stamps(stamps_ns: np.ndarray) -> tuple[np.ndarray, StampReport]:
    """Order of a stream by stamp with duplicates removed.

    Args:
        stamps_ns: (N,) int64 stamps in arrival order.
    Returns:
        ``(keep (K,) int64 indices into stamps_ns sorted by stamp, first occurrence of each
        stamp kept; report)``. ``out_of_order`` counts messages whose stamp is lower than the
        one before it in arrival order.
    """
    s = np.asarray(stamps_ns, dtype=np.int64).reshape(-1)
    if s.size == 0:
        return np.zeros(0, dtype=np.int64), StampReport()
    out_of_order = int(np.sum(np.diff(s) < 0))
    order = np.argsort(s, kind="stable")
    sorted_s = s[order]
    first = np.ones(s.size, dtype=bool)
    first[1:] = sorted_s[1:] != sorted_s[:-1]
    return order[first].astype(np.int64), StampReport(duplicates=int(np.sum(~first)), out_of_order=out_of_order)


def match_stamps(query_ns: np.ndarray, ref_ns: np.ndarray, tol_ns: int = 0) -> np.ndarray:
    """Match each query stamp to at most one reference stamp, one-to-one.

    Args:
        query_ns: (M,) int64 stamps (e.g. images), any order.
        ref_ns: (N,) int64 stamps (e.g. FV labels), unique.
        tol_ns: 0 for exact matching; otherwise the nearest reference within ``tol_ns``.
            A reference claimed by several queries goes to the closest one (ties: the
            earlier query).
    Returns:
        (M,) int64 index into ``ref_ns`` or -1 where there is no match.
    """
    q = np.asarray(query_ns, dtype=np.int64).reshape(-1)
    r = np.asarray(ref_ns, dtype=np.int64).reshape(-1)
    out = np.full(q.size, -1, dtype=np.int64)
    if q.size == 0 or r.size == 0:
        return out
    order = np.argsort(r, kind="stable")
    rs = r[order]
    pos = np.searchsorted(rs, q)
    lo = np.clip(pos - 1, 0, rs.size - 1)
    hi = np.clip(pos, 0, rs.size - 1)
    d_lo = np.abs(q - rs[lo])
    d_hi = np.abs(q - rs[hi])
    best = np.where(d_hi < d_lo, hi, lo)
    dist = np.minimum(d_lo, d_hi)
    ok = dist <= int(tol_ns)
    # one-to-one: for each reference keep the closest query
    claimed: dict[int, int] = {}
    for qi in np.flatnonzero(ok)[np.argsort(dist[ok], kind="stable")]:
        ri = int(best[qi])
        if ri not in claimed:
            claimed[ri] = int(qi)
    for ri, qi in claimed.items():
        out[qi] = order[ri]
    return out


@dataclass(frozen=True)
class PoseTrack:
    """Odometry poses ``T_odom_base`` sorted by strictly increasing stamp.

    Attributes:
        stamps_ns: (N,) int64.
        T: (N, 4, 4) float64 rigid transforms.
        max_gap_ns: widest stamp gap interpolated across; a stamp inside a wider gap is not
            covered (the track has a hole there).
    """

    stamps_ns: np.ndarray
    T: np.ndarray
    max_gap_ns: int

    def __post_init__(self) -> None:
        if self.stamps_ns.ndim != 1 or self.T.shape != (self.stamps_ns.size, 4, 4):
            raise ValueError(f"PoseTrack: stamps {self.stamps_ns.shape} and poses {self.T.shape} disagree")
        if self.stamps_ns.size > 1 and np.any(np.diff(self.stamps_ns) <= 0):
            raise ValueError("PoseTrack: stamps must be strictly increasing")

    def __len__(self) -> int:
        return int(self.stamps_ns.size)

    def gaps(self) -> list[tuple[int, int]]:
        """(start_ns, end_ns) of every gap between consecutive samples wider than ``max_gap_ns``."""
        if len(self) < 2:
            return []
        d = np.diff(self.stamps_ns)
        idx = np.flatnonzero(d > self.max_gap_ns)
        return [(int(self.stamps_ns[i]), int(self.stamps_ns[i + 1])) for i in idx]

    def interpolate(self, stamp_ns: int) -> tuple[np.ndarray | None, str]:
        """Pose (4, 4) at ``stamp_ns`` or ``(None, reason)`` where the track does not cover it."""
        s = self.stamps_ns
        t = int(stamp_ns)
        if len(self) == 0 or t < s[0] or t > s[-1]:
            return None, NOT_COVERED
        i = int(np.searchsorted(s, t, side="left"))
        if s[i] == t:
            return self.T[i].copy(), ""
        t0, t1 = int(s[i - 1]), int(s[i])
        if t1 - t0 > self.max_gap_ns:
            return None, IN_GAP
        alpha = (t - t0) / (t1 - t0)
        return interpolate_T(self.T[i - 1], self.T[i], alpha), ""


def build_pose_track(
    stamps_ns: np.ndarray, T: np.ndarray, max_gap_ns: int
) -> tuple[PoseTrack, dict[str, int]]:
    """Sort odometry samples by stamp, drop duplicates and non-rigid / non-finite poses.

    Args:
        stamps_ns: (N,) int64 in arrival order.
        T: (N, 4, 4) poses (rows with NaN/Inf or a non-orthonormal rotation are dropped).
        max_gap_ns: see :class:`PoseTrack`.
    Returns:
        ``(track, counts)`` with counts of ``duplicate``, ``out_of_order`` and ``invalid`` samples.
    """
    stamps_ns = np.asarray(stamps_ns, dtype=np.int64).reshape(-1)
    T = np.asarray(T, dtype=np.float64).reshape(-1, 4, 4)
    valid = np.array([is_rigid(x, tol=1e-4) for x in T], dtype=bool) if T.size else np.zeros(0, bool)
    invalid = int(np.sum(~valid))
    idx_valid = np.flatnonzero(valid)
    keep, rep = clean_stamps(stamps_ns[idx_valid])
    keep = idx_valid[keep]
    track = PoseTrack(stamps_ns[keep], T[keep], int(max_gap_ns))
    return track, {"duplicate": rep.duplicates, "out_of_order": rep.out_of_order, "invalid": invalid}
