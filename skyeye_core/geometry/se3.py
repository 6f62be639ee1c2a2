"""Rigid transforms (SE(3)) as 4x4 numpy arrays.

Naming: ``T_a_b`` maps points from frame ``b`` into frame ``a``; chains read
``T_a_c = T_a_b @ T_b_c``. Quaternions are ``(x, y, z, w)`` like ROS messages.
All functions are pure and accept float64 or float32 input; they return float64.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "make_T",
    "inv_T",
    "transform_points",
    "quat_to_R",
    "R_to_quat",
    "rpy_to_R",
    "R_to_rpy",
    "slerp",
    "interpolate_T",
    "is_rigid",
]


def make_T(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Build a 4x4 transform from a rotation ``R`` (3, 3) and translation ``t`` (3,)."""
    T = np.eye(4)
    T[:3, :3] = np.asarray(R, dtype=np.float64)
    T[:3, 3] = np.asarray(t, dtype=np.float64).reshape(3)
    return T


def inv_T(T_a_b: np.ndarray) -> np.ndarray:
    """Rigid inverse ``T_b_a`` of ``T_a_b`` (4, 4) using R^T (no general inverse)."""
    T_a_b = np.asarray(T_a_b, dtype=np.float64)
    R = T_a_b[:3, :3]
    t = T_a_b[:3, 3]
    return make_T(R.T, -R.T @ t)


def transform_points(T_a_b: np.ndarray, p_b: np.ndarray) -> np.ndarray:
    """Map points ``p_b`` (N, 3) expressed in frame b into frame a -> (N, 3)."""
    p_b = np.asarray(p_b, dtype=np.float64)
    T_a_b = np.asarray(T_a_b, dtype=np.float64)
    return p_b @ T_a_b[:3, :3].T + T_a_b[:3, 3]


def quat_to_R(q_xyzw: np.ndarray, *, tol: float = 1e-3) -> np.ndarray:
    """Rotation matrix (3, 3) from a unit quaternion ``(x, y, z, w)``.

    Raises ValueError when the quaternion is not finite or its norm differs from 1
    by more than ``tol`` (a non-unit quaternion usually means a corrupt message).
    """
    q = np.asarray(q_xyzw, dtype=np.float64).reshape(4)
    if not np.all(np.isfinite(q)):
        raise ValueError(f"quaternion {q.tolist()} is not finite")
    n = np.linalg.norm(q)
    if abs(n - 1.0) > tol:
        raise ValueError(f"quaternion {q.tolist()} has norm {n:.6f}, expected 1")
    x, y, z, w = q / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def R_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion ``(x, y, z, w)`` with w >= 0 from a rotation matrix (3, 3)."""
    R = np.asarray(R, dtype=np.float64)
    tr = np.trace(R)
    if tr > 0:
        s = np.sqrt(tr + 1.0) * 2
        w = 0.25 * s
        x = (R[2, 1] - R[1, 2]) / s
        y = (R[0, 2] - R[2, 0]) / s
        z = (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2]) * 2
        w = (R[2, 1] - R[1, 2]) / s
        x = 0.25 * s
        y = (R[0, 1] + R[1, 0]) / s
        z = (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] > R[2, 2]:
        s = np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2]) * 2
        w = (R[0, 2] - R[2, 0]) / s
        x = (R[0, 1] + R[1, 0]) / s
        y = 0.25 * s
        z = (R[1, 2] + R[2, 1]) / s
    else:
        s = np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1]) * 2
        w = (R[1, 0] - R[0, 1]) / s
        x = (R[0, 2] + R[2, 0]) / s
        y = (R[1, 2] + R[2, 1]) / s
        z = 0.25 * s
    q = np.array([x, y, z, w])
    q /= np.linalg.norm(q)
    return q if q[3] >= 0 else -q


def rpy_to_R(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation (3, 3) from roll/pitch/yaw in radians, ROS convention R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def R_to_rpy(R: np.ndarray) -> tuple[float, float, float]:
    """Inverse of :func:`rpy_to_R`: (roll, pitch, yaw) in radians."""
    R = np.asarray(R, dtype=np.float64)
    pitch = float(np.arcsin(np.clip(-R[2, 0], -1.0, 1.0)))
    roll = float(np.arctan2(R[2, 1], R[2, 2]))
    yaw = float(np.arctan2(R[1, 0], R[0, 0]))
    return roll, pitch, yaw


def slerp(q0_xyzw: np.ndarray, q1_xyzw: np.ndarray, alpha: float) -> np.ndarray:
    """Spherical linear interpolation between unit quaternions; ``alpha`` in [0, 1]."""
    q0 = np.asarray(q0_xyzw, dtype=np.float64)
    q1 = np.asarray(q1_xyzw, dtype=np.float64)
    dot = float(np.dot(q0, q1))
    if dot < 0.0:  # take the short way round
        q1 = -q1
        dot = -dot
    if dot > 0.9995:
        q = q0 + alpha * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    s = np.sin(theta)
    q = (np.sin((1 - alpha) * theta) * q0 + np.sin(alpha * theta) * q1) / s
    return q / np.linalg.norm(q)


def interpolate_T(T0: np.ndarray, T1: np.ndarray, alpha: float) -> np.ndarray:
    """Pose between ``T0`` and ``T1`` (both ``T_world_body``): linear translation, SLERP rotation."""
    q = slerp(R_to_quat(T0[:3, :3]), R_to_quat(T1[:3, :3]), alpha)
    t = (1 - alpha) * np.asarray(T0)[:3, 3] + alpha * np.asarray(T1)[:3, 3]
    return make_T(quat_to_R(q), t)


def is_rigid(T: np.ndarray, tol: float = 1e-5) -> bool:
    """True when ``T`` (4, 4) is finite with an orthonormal, right-handed rotation."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        return False
    R = T[:3, :3]
    return bool(
        np.allclose(R @ R.T, np.eye(3), atol=tol)
        and abs(np.linalg.det(R) - 1.0) < tol
        and np.allclose(T[3], [0, 0, 0, 1], atol=tol)
    )
