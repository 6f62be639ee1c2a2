"""Step 6a: RANSAC ellipse fit in the ground plane (our own implementation).

Model: the conic ``A x^2 + B xy + C y^2 + D x + E y + F = 0`` with ``B^2 - 4AC < 0``.
* Hypotheses: the conic through 5 random points (null vector of the 5 x 6 design matrix), all drawn at once and
  solved with one batched SVD; non-ellipses and ellipses with a semi-axis above ``max_semi_axis`` are rejected.
* Score: number of points whose Sampson distance ``|F(p)| / |grad F(p)|`` (a first-order geometric distance) is
  below ``inlier_m``.
* Refit: the direct least-squares ellipse fit (Fitzgibbon's constraint ``4AC - B^2 = 1``, solved in the numerically
  stable split form of Halir and Flusser) on the best hypothesis' inliers; the hypothesis is kept if that fails.
Coordinates are normalised (zero mean, unit RMS radius) before fitting.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Ellipse", "conic_from_points", "conic_to_ellipse", "ellipse_to_conic", "sampson_distance", "fit_ellipse_direct",
           "fit_ellipse_ransac"]


@dataclass(frozen=True)
class Ellipse:
    """Ellipse in a 2-D frame: centre ``(cx, cy)``, semi-axes ``a >= b``, ``theta`` = angle of the a-axis from +x
    towards +y, radians in [-pi/2, pi/2)."""

    cx: float
    cy: float
    a: float
    b: float
    theta: float
    num_inliers: int = 0


def _design(p: np.ndarray) -> np.ndarray:
    x, y = p[..., 0], p[..., 1]
    return np.stack([x * x, x * y, y * y, x, y, np.ones_like(x)], axis=-1)


def conic_from_points(p5: np.ndarray) -> np.ndarray:
    """Conic coefficients (..., 6) through 5 points ``p5`` (..., 5, 2) (unit-norm null vector)."""
    _, _, vh = np.linalg.svd(_design(p5))
    return vh[..., -1, :]


def conic_to_ellipse(c: np.ndarray) -> tuple[float, float, float, float, float] | None:
    """``(cx, cy, a, b, theta)`` of conic ``c`` (6,), or None when it is not a real, non-degenerate ellipse."""
    A, B, C, D, E, F = (float(v) for v in c)
    disc = B * B - 4 * A * C
    if not disc < -1e-12 * max(1.0, A * A + C * C):
        return None
    M = np.array([[2 * A, B], [B, 2 * C]])
    try:
        xc, yc = np.linalg.solve(M, [-D, -E])
    except np.linalg.LinAlgError:
        return None
    F0 = A * xc * xc + B * xc * yc + C * yc * yc + D * xc + E * yc + F
    lam, vec = np.linalg.eigh(np.array([[A, B / 2], [B / 2, C]]))
    with np.errstate(divide="ignore", invalid="ignore"):
        ax2 = -F0 / lam
    if not np.all(np.isfinite(ax2)) or np.any(ax2 <= 0):
        return None
    axes = np.sqrt(ax2)
    i = int(np.argmax(axes))
    theta = float(np.arctan2(vec[1, i], vec[0, i]))
    theta = (theta + np.pi / 2) % np.pi - np.pi / 2  # an axis, not a direction: [-pi/2, pi/2)
    return float(xc), float(yc), float(axes[i]), float(axes[1 - i]), theta


def ellipse_to_conic(cx: float, cy: float, a: float, b: float, theta: float) -> np.ndarray:
    """Conic coefficients (6,) of an ellipse (for tests and round trips)."""
    ct, st = np.cos(theta), np.sin(theta)
    A = ct * ct / a**2 + st * st / b**2
    C = st * st / a**2 + ct * ct / b**2
    B = 2 * ct * st * (1 / a**2 - 1 / b**2)
    D = -2 * A * cx - B * cy
    E = -B * cx - 2 * C * cy
    F = A * cx * cx + B * cx * cy + C * cy * cy - 1
    return np.array([A, B, C, D, E, F])


def sampson_distance(conics: np.ndarray, p: np.ndarray) -> np.ndarray:
    """First-order distance of points ``p`` (N, 2) to conics (K, 6) -> (N, K) (or (N,) for one conic (6,))."""
    single = conics.ndim == 1
    H = np.atleast_2d(conics)
    x, y = p[:, 0:1], p[:, 1:2]
    val = _design(p) @ H.T
    gx = 2 * H[:, 0] * x + H[:, 1] * y + H[:, 3]
    gy = H[:, 1] * x + 2 * H[:, 2] * y + H[:, 4]
    d = np.abs(val) / np.maximum(np.sqrt(gx * gx + gy * gy), 1e-12)
    return d[:, 0] if single else d


def fit_ellipse_direct(p: np.ndarray) -> np.ndarray | None:
    """Direct least-squares ellipse conic (6,) of points ``p`` (N >= 5, 2), or None when degenerate."""
    if len(p) < 5:
        return None
    x, y = p[:, 0], p[:, 1]
    D1 = np.stack([x * x, x * y, y * y], axis=1)
    D2 = np.stack([x, y, np.ones_like(x)], axis=1)
    S1, S2, S3 = D1.T @ D1, D1.T @ D2, D2.T @ D2
    try:
        T = -np.linalg.solve(S3, S2.T)
    except np.linalg.LinAlgError:
        return None
    M = S1 + S2 @ T
    M = np.array([M[2] / 2, -M[1], M[0] / 2])  # inv(C1) @ M for C1 = [[0, 0, 2], [0, -1, 0], [2, 0, 0]]
    try:
        _, vecs = np.linalg.eig(M)
    except np.linalg.LinAlgError:
        return None
    vecs = np.real(vecs)
    cond = 4 * vecs[0] * vecs[2] - vecs[1] ** 2
    ok = np.flatnonzero(cond > 0)
    if len(ok) == 0:
        return None
    a1 = vecs[:, ok[0]]
    return np.concatenate([a1, T @ a1])


def fit_ellipse_ransac(
    points: np.ndarray,
    *,
    iterations: int = 200,
    inlier_m: float = 0.15,
    min_points: int = 5,
    max_semi_axis: float = np.inf,
    rng: np.random.Generator | int | None = 0,
    refit: bool = True,
    max_points: int = 2000,
) -> Ellipse | None:
    """Robust ellipse through ``points`` (N, 2) metres, or None when no hypothesis is an ellipse.

    Args:
        iterations: number of random minimal sets.
        inlier_m: Sampson-distance inlier threshold, metres.
        min_points: size of each random set (>= 5; > 5 gives least-squares hypotheses).
        max_semi_axis: reject ellipses with a longer semi-axis (metres).
        rng: generator or seed (fixed seed = reproducible).
        max_points: more points are randomly subsampled to this many (bounds the cost).
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    n = len(p)
    if n < max(5, min_points):
        return None
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    if n > max_points:
        p = p[np.sort(rng.choice(n, size=max_points, replace=False))]
        n = max_points
    mean = p.mean(axis=0)
    scale = float(np.sqrt(((p - mean) ** 2).sum(axis=1).mean()))
    if not scale > 1e-9:
        return None
    q = (p - mean) / scale
    thr = inlier_m / scale
    k = max(5, int(min_points))
    # one random k-subset per iteration (argsort of uniforms = sampling without replacement)
    if n <= 64:
        idx = np.argsort(rng.random((iterations, n)), axis=1)[:, :k]
    else:
        idx = rng.integers(0, n, size=(iterations, k))
    H = conic_from_points(q[idx])  # (I, 6)
    dist = sampson_distance(H, q)  # (N, I)
    counts = (dist < thr).sum(axis=0)
    best_i = -1
    for i in np.argsort(-counts, kind="stable"):
        e = conic_to_ellipse(H[i])
        if e is not None and e[2] * scale <= max_semi_axis:
            best_i = int(i)
            break
    if best_i < 0:
        return None
    conic, best_n = H[best_i], int(counts[best_i])
    if refit:
        inl = dist[:, best_i] < thr
        c2 = fit_ellipse_direct(q[inl])
        if c2 is not None:
            e2 = conic_to_ellipse(c2)
            if e2 is not None and e2[2] * scale <= max_semi_axis:
                n2 = int((sampson_distance(c2, q) < thr).sum())
                if n2 >= best_n:
                    conic, best_n = c2, n2
    cx, cy, a, b, th = conic_to_ellipse(conic)
    return Ellipse(float(cx * scale + mean[0]), float(cy * scale + mean[1]), a * scale, b * scale, th, best_n)
