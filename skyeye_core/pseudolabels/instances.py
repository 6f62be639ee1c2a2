"""Step 5, instances: DBSCAN (scikit-learn) on the consistent points of one dynamic class.

Points are first reduced to one per ``voxel_m`` voxel, which bounds DBSCAN's cost (neighbourhoods of a dense
near-field car otherwise hold thousands of points) and makes ``min_samples`` and ``min_cluster_points`` count
occupied voxels rather than pixels. Noise (DBSCAN label -1) and clusters smaller than ``min_cluster_points`` are
dropped: this is what removes the depth outliers of glass and reflective surfaces.
"""

from __future__ import annotations

import numpy as np
from sklearn.cluster import DBSCAN

__all__ = ["cluster_points"]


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
        One (M_j, 3) float array of (downsampled) points per kept cluster, largest first.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(p) == 0:
        return []
    if voxel_m:
        q = np.floor(p / voxel_m).astype(np.int64)
        _, idx = np.unique(q, axis=0, return_index=True)
        p = p[np.sort(idx)]
    if len(p) < min(min_samples, min_cluster_points):
        return []
    feats = p if in_3d else p[:, [0, 2]]
    labels = DBSCAN(eps=eps_m, min_samples=min_samples, n_jobs=1).fit_predict(feats)
    out = []
    if (labels >= 0).any():
        sizes = np.bincount(labels[labels >= 0])
        for lab in np.argsort(-sizes, kind="stable"):
            if sizes[lab] >= min_cluster_points:
                out.append(p[labels == lab])
    return out
