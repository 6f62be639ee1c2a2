"""Step 5, instances: DBSCAN (scikit-learn) on the consistent points of one dynamic class.

Points are first reduced to one per ``voxel_m`` voxel, which bounds DBSCAN's cost (neighbourhoods of a dense
near-field car otherwise hold thousands of points) and makes ``min_samples`` and ``min_cluster_points`` count
occupied voxels rather than pixels. Noise (DBSCAN label -1) and clusters smaller than ``min_cluster_points`` are
dropped: this is what removes the depth outliers of glass and reflective surfaces.
"""

from __future__ import annotations

import numpy as np
from sklearn.cluster import DBSCAN

__all__ = ["cluster_points", "voxel_representatives"]


def _voxel_keys(p: np.ndarray, voxel_m: float, ids: np.ndarray | None = None) -> np.ndarray:
    q = np.floor(np.asarray(p, dtype=np.float64) / voxel_m).astype(np.int64)
    q -= q.min(axis=0)
    span = q.max(axis=0) + 1
    key = q[:, 0]
    for k in range(1, q.shape[1]):
        key = key * span[k] + q[:, k]
    return key if ids is None else key * 256 + ids.astype(np.int64)


def voxel_representatives(points: np.ndarray, voxel_m: float, ids: np.ndarray | None = None,
                          flags: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray | None]:
    """One point per occupied (voxel, id): ``(index array into points, flags OR-ed over each voxel or None)``.

    Args:
        points: (N, D) metres (D = 2 or 3); ids: (N,) class ids kept apart (None = one class).
        flags: (N,) bool per point (e.g. "on the t0 surface").
    """
    if len(points) == 0:
        return np.zeros(0, dtype=np.int64), (np.zeros(0, dtype=bool) if flags is not None else None)
    _, rep, inv = np.unique(_voxel_keys(points, voxel_m, ids), return_index=True, return_inverse=True)
    if flags is None:
        return rep, None
    return rep, np.bincount(inv.reshape(-1), weights=np.asarray(flags, dtype=np.float64), minlength=len(rep)) > 0


def cluster_points(
    points: np.ndarray,
    *,
    eps_m: float,
    min_samples: int,
    min_cluster_points: int,
    voxel_m: float | None = 0.1,
    in_3d: bool = True,
) -> list[np.ndarray]:
    """Clusters of ``points`` (N, 3) metres (camera frame: x right, y down, z forward).

    Args:
        eps_m, min_samples: DBSCAN parameters (Euclidean metric).
        min_cluster_points: smallest kept cluster, in (downsampled) points.
        voxel_m: downsampling voxel before DBSCAN (None = none).
        in_3d: cluster in (x, y, z); False clusters in the ground plane (x, z).
    Returns:
        One index array into ``points`` per kept cluster (all its points; noise points belong to none), largest
        first. Cluster sizes count occupied voxels.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(p) == 0:
        return []
    if voxel_m:
        _, rep, inverse = np.unique(_voxel_keys(p, voxel_m), return_index=True, return_inverse=True)
    else:
        rep, inverse = np.arange(len(p)), np.arange(len(p))
    if len(rep) < min(min_samples, min_cluster_points):
        return []
    feats = p[rep] if in_3d else p[rep][:, [0, 2]]
    labels_rep = DBSCAN(eps=eps_m, min_samples=min_samples, n_jobs=1).fit_predict(feats)
    out = []
    if (labels_rep >= 0).any():
        labels = labels_rep[inverse.reshape(-1)]
        sizes = np.bincount(labels_rep[labels_rep >= 0])
        for lab in np.argsort(-sizes, kind="stable"):
            if sizes[lab] >= min_cluster_points:
                out.append(np.flatnonzero(labels == lab))
    return out
