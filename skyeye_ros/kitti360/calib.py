"""KITTI-360 calibration files -> the rectified camera and the SkyEye frames.

Formats (official devkit, kitti360scripts/devkits/commons/loadCalibration.py and helpers/project.py):

* ``calibration/perspective.txt``: lines ``KEY: v1 v2 ...``; ``S_rect_00`` = rectified size W H,
  ``R_rect_00`` = 3x3 rectifying rotation (row-major), ``P_rect_00`` = 3x4 projection of the
  rectified image (row-major; fx, cx, fy, cy in pixels of an ``S_rect_00`` image).
* ``calibration/calib_cam_to_pose.txt``: lines ``image_0N: 12 values``, the 3x4 row-major
  ``T_pose_cam`` of the *unrectified* camera N in the vehicle pose (GPS/IMU) frame.
* The devkit's rectified camera-0 pose is ``pose @ T_pose_cam @ inv(R_rect)`` (R_rect padded to 4x4),
  so ``T_pose_rect = T_pose_cam @ inv(R_rect)``.

Frames written to the bag (docs/kitti360.md):

* The KITTI-360 pose frame is the OXTS frame: x forward, y right, z down.
* ``base_link`` (REP-103 and DESIGN.md section 4: x forward, y left, z up) is the pose frame turned
  180 deg about its x axis and moved straight down so that its xy-plane is the ground under the
  camera: ``T_base_cam[2, 3]`` is the camera height (``camera_height_m``, default 1.55 m), as
  everything downstream (IPM, grid origin) assumes.
* The camera frame is the rectified camera's optical frame (x right, y down, z forward).

Text values carry 6-10 significant digits, so rotations are projected onto the nearest rotation
(changes below 1e-6) before they go into messages.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skyeye_core.errors import InputError
from skyeye_core.geometry import inv_T, make_T

__all__ = ["Perspective", "Rig", "read_key_values", "read_perspective", "read_cam_to_pose", "nearest_rotation",
           "make_rig", "R_POSE_BASE", "DEFAULT_CAMERA_HEIGHT_M"]

# base_link axes in the KITTI-360 pose frame (x forward, y right, z down): 180 deg about x.
R_POSE_BASE = np.diag([1.0, -1.0, -1.0])
DEFAULT_CAMERA_HEIGHT_M = 1.55  # rectified camera 00 above the road (skyeye-reference.md section 1.3)


def read_key_values(path: Path) -> dict[str, tuple[int, list[str]]]:
    """``{key: (line number, [value strings])}`` of a ``KEY: values`` text file (InputError when missing)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: calibration file missing; expected the KITTI-360 calibration folder "
                         "(calibration.zip: perspective.txt, calib_cam_to_pose.txt)")
    out: dict[str, tuple[int, list[str]]] = {}
    for n, line in enumerate(path.read_text(errors="replace").splitlines(), start=1):
        if ":" not in line:
            continue
        key, _, rest = line.partition(":")
        out.setdefault(key.strip(), (n, rest.split()))
    return out


def _numbers(path: Path, kv: dict, key: str, count: int) -> np.ndarray:
    if key not in kv:
        raise InputError(f"{path}: no {key} line; expected '{key}: <{count} numbers>'")
    n, vals = kv[key]
    if len(vals) != count:
        raise InputError(f"{path} line {n}: {key} has {len(vals)} values; expected {count}")
    try:
        arr = np.array([float(v) for v in vals], dtype=np.float64)
    except ValueError:
        raise InputError(f"{path} line {n}: {key} has a value that is not a number; expected {count} numbers") from None
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{path} line {n}: {key} has a non-finite value")
    return arr


def nearest_rotation(R: np.ndarray, what: str = "rotation") -> np.ndarray:
    """The rotation closest to ``R`` (3, 3) in the Frobenius norm; InputError when ``R`` is far from one."""
    R = np.asarray(R, dtype=np.float64)
    u, _, vt = np.linalg.svd(R)
    Q = u @ vt
    if np.linalg.det(Q) < 0 or np.abs(Q - R).max() > 1e-3:
        raise InputError(f"{what}: {np.round(R, 6).tolist()} is not a rotation matrix (det {np.linalg.det(R):.4f}); "
                         "expected an orthonormal, right-handed 3x3 block")
    return Q


@dataclass(frozen=True)
class Perspective:
    """Rectified camera 00 of ``perspective.txt``: P (3, 4), R_rect (3, 3), size (W, H)."""

    P_rect: np.ndarray
    R_rect: np.ndarray
    size_wh: tuple[int, int]

    @property
    def K(self) -> np.ndarray:
        """(3, 3) intrinsics of the rectified image (``P_rect[:, :3]``)."""
        return self.P_rect[:, :3].copy()


def read_perspective(path: Path, camera: str = "00") -> Perspective:
    """``P_rect_<camera>``, ``R_rect_<camera>``, ``S_rect_<camera>`` of ``perspective.txt``."""
    path = Path(path)
    kv = read_key_values(path)
    P = _numbers(path, kv, f"P_rect_{camera}", 12).reshape(3, 4)
    R = nearest_rotation(_numbers(path, kv, f"R_rect_{camera}", 9).reshape(3, 3), f"{path}: R_rect_{camera}")
    S = _numbers(path, kv, f"S_rect_{camera}", 2)
    W, H = int(round(S[0])), int(round(S[1]))
    if W <= 0 or H <= 0 or abs(S[0] - W) > 1e-6 or abs(S[1] - H) > 1e-6:
        raise InputError(f"{path}: S_rect_{camera} is {S.tolist()}; expected a positive integer size W H")
    if P[0, 0] <= 0 or P[1, 1] <= 0 or abs(P[2, 2] - 1.0) > 1e-9 or abs(P[0, 1]) > 1e-9:
        raise InputError(f"{path}: P_rect_{camera} is {P.tolist()}; expected [[fx, 0, cx, tx], [0, fy, cy, 0], [0, 0, 1, 0]]")
    return Perspective(P, R, (W, H))


def read_cam_to_pose(path: Path, camera: str = "image_00") -> np.ndarray:
    """``T_pose_cam`` (4, 4) of ``camera`` in ``calib_cam_to_pose.txt`` (rotation made orthonormal)."""
    path = Path(path)
    kv = read_key_values(path)
    T = np.eye(4)
    T[:3, :] = _numbers(path, kv, camera, 12).reshape(3, 4)
    T[:3, :3] = nearest_rotation(T[:3, :3], f"{path}: {camera}")
    return T


@dataclass(frozen=True)
class Rig:
    """The camera and vehicle frames of one KITTI-360 calibration.

    Attributes:
        K: (3, 3) intrinsics of the rectified image of size ``size_wh`` (W, H).
        size_wh: rectified image size (``S_rect_00``).
        T_pose_rect: (4, 4) rectified camera optical frame in the KITTI-360 pose frame.
        T_pose_base: (4, 4) base_link in the pose frame (see the module docstring).
        T_base_cam: (4, 4) rectified camera in base_link (what /tf_static carries).
    """

    K: np.ndarray
    size_wh: tuple[int, int]
    T_pose_rect: np.ndarray
    T_pose_base: np.ndarray
    T_base_cam: np.ndarray

    @property
    def camera_height_m(self) -> float:
        return float(self.T_base_cam[2, 3])


def make_rig(persp: Perspective, T_pose_cam: np.ndarray, camera_height_m: float = DEFAULT_CAMERA_HEIGHT_M) -> Rig:
    """Frames of the rectified camera 00 (``T_pose_rect = T_pose_cam @ inv(R_rect)``) and base_link."""
    if not np.isfinite(camera_height_m) or camera_height_m <= 0:
        raise InputError(f"--camera-height-m {camera_height_m}: expected the camera height above the road in metres (> 0)")
    R_rect4 = make_T(persp.R_rect, np.zeros(3))
    T_pose_rect = np.asarray(T_pose_cam, dtype=np.float64) @ inv_T(R_rect4)
    T_pose_rect[:3, :3] = nearest_rotation(T_pose_rect[:3, :3], "T_pose_rect")
    z_cam = (R_POSE_BASE.T @ T_pose_rect[:3, 3])[2]  # camera height above the pose origin (base axes)
    drop = float(camera_height_m) - z_cam
    T_pose_base = make_T(R_POSE_BASE, R_POSE_BASE @ np.array([0.0, 0.0, -drop]))
    T_base_cam = inv_T(T_pose_base) @ T_pose_rect
    return Rig(persp.K, persp.size_wh, T_pose_rect, T_pose_base, T_base_cam)
