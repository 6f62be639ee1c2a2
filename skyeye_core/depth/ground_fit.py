"""The road plane seen by a depth map, and the camera tilt it implies: a calibration check of ``T_base_cam``.

The geometric depth source and the BEV lift trust the extrinsics' ground plane (base_link's ``z = 0``). A depth
map that does not depend on them (the network's ``depth_pred/``, or ``depth_gt/`` in a test) gives a second
estimate: the road pixels back-projected with their depth lie on the true road plane. Per frame, a plane is fitted
to those points (least squares, twice re-fitted without the points beyond 3 robust sigmas); over a drive the
per-frame up-vectors and heights are combined by their median. The result is the rotation that carries the
recorded base frame onto the road the depth sees, as a **pitch** (about base y) and **roll** (about base x)
correction (:func:`tilt_deg`: a camera recorded 2 degrees further down than it looks gives pitch -2), the camera
height above that road, and the corrected ``T_base_cam`` to extract with (``skyeye extract --T-base-cam
'x y z roll pitch yaw'``).

Accuracy is the depth's: a depth map biased by ``b`` (relative) on the road moves the plane's height by ``b``,
not its tilt; a tilt appears only from a bias that changes with range. The session-10 network's road depth is
within 1.5 % of a correct plane per frame on the tuning towns. A network trained with the ground-plane term on the
same miscalibrated extrinsics has learnt their plane and cannot check them: use one trained on other drives (the
shipped model) or without that term.

Frames: camera optical (x right, y down, z forward); base_link (x forward, z up) on the road. numpy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..classes import FV_CLASSES
from ..geometry import R_to_rpy, unproject

__all__ = ["road_points", "fit_plane", "extrinsics_plane", "tilt_deg", "corrected_T_base_cam", "GroundEstimate",
           "estimate_ground", "estimate_extract_ground"]

_ROAD = FV_CLASSES.index("road")


def road_points(depth_m: np.ndarray, fv_labels: np.ndarray, K: np.ndarray, min_m: float = 3.0, max_m: float = 40.0,
                stride: int = 2) -> np.ndarray:
    """Camera-frame points ``(N, 3)`` metres of the road pixels (every ``stride``-th row and column) whose z-depth is
    in ``[min_m, max_m]``.

    Args:
        depth_m: (H, W) z-depth, 0 / non-finite = none. fv_labels: (H, W) FV ids. K: (3, 3) of that image size.
    """
    if np.shape(depth_m) != np.shape(fv_labels):
        raise ValueError(f"road_points: depth {np.shape(depth_m)} and labels {np.shape(fv_labels)} differ in size")
    d = np.asarray(depth_m, np.float64)[::stride, ::stride]
    lab = np.asarray(fv_labels)[::stride, ::stride]
    v, u = np.nonzero((lab == _ROAD) & np.isfinite(d) & (d >= min_m) & (d <= max_m))
    return unproject(K, np.stack([u, v], axis=1) * stride, d[v, u])


def fit_plane(points: np.ndarray, min_points: int = 200, refits: int = 2, k_sigma: float = 3.0
              ) -> tuple[np.ndarray, float, float] | None:
    """Plane through ``points`` (N, 3) camera frame: ``(n_up (3,), height_m, rms_m)`` with ``n_up . p = -height_m``
    on the plane, ``n_up`` the unit normal on the camera's side of the plane (up for a camera above the road), ``height_m`` the camera's
    distance above it, ``rms_m`` the inliers' residual; None with fewer than ``min_points`` (inliers)."""
    P = np.asarray(points, np.float64)
    keep = np.ones(len(P), bool)
    for it in range(refits + 1):
        if int(keep.sum()) < min_points:
            return None
        c = P[keep].mean(0)
        n = np.linalg.svd(P[keep] - c, full_matrices=False)[2][2]
        if c @ n > 0:  # the camera is above the road: its points have n_up . p = -height < 0
            n = -n
        r = (P - c) @ n
        if it < refits:
            mad = float(np.median(np.abs(r[keep] - np.median(r[keep])))) * 1.4826
            keep = np.abs(r) <= k_sigma * max(mad, 1e-3)
    return n, float(-(c @ n)), float(np.sqrt(np.mean(r[keep] ** 2)))


def extrinsics_plane(T_base_cam: np.ndarray) -> tuple[np.ndarray, float]:
    """The ground plane base ``z = 0`` in the camera frame: ``(n_up (3,), height_m)`` as :func:`fit_plane`."""
    T = np.asarray(T_base_cam, np.float64)
    return T[:3, :3].T @ np.array([0.0, 0.0, 1.0]), float(T[2, 3])


def tilt_deg(T_base_cam: np.ndarray, n_up_cam: np.ndarray) -> tuple[float, float]:
    """``(pitch, roll)`` degrees of the road's up vector ``n_up_cam`` in the recorded base frame: the rotations about
    base y and x that bring it onto base z (the correction to apply to the recorded extrinsics). A camera recorded
    2 degrees further down than it is gives pitch -2 (for the optical frame in base_link, whose ROS roll is
    -90 - camera pitch, the recorded roll is then 2 degrees too negative: -92 instead of -90 for a level camera)."""
    m = np.asarray(T_base_cam, np.float64)[:3, :3] @ np.asarray(n_up_cam, np.float64)
    return math.degrees(math.atan2(-m[0], m[2])), math.degrees(math.atan2(m[1], m[2]))


def corrected_T_base_cam(T_base_cam: np.ndarray, n_up_cam: np.ndarray, height_m: float) -> np.ndarray:
    """``T_base_cam`` (4, 4) rotated by the smallest rotation that makes its base z the road's up vector (its axis
    is horizontal, so the heading changes only to second order: 0.03 degrees for a 2 / 1.5 degree tilt), with the
    camera ``height_m`` above the road (x, y kept)."""
    T = np.asarray(T_base_cam, np.float64).copy()
    m = T[:3, :3] @ (np.asarray(n_up_cam, np.float64) / np.linalg.norm(n_up_cam))
    ez = np.array([0.0, 0.0, 1.0])
    axis = np.cross(m, ez)
    s, c = float(np.linalg.norm(axis)), float(m @ ez)
    if s > 1e-12:
        k = axis / s
        Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        Rd = np.eye(3) + s * Kx + (1 - c) * (Kx @ Kx)
        T[:3, :3] = Rd @ T[:3, :3]
    T[2, 3] = height_m
    return T


@dataclass(frozen=True)
class GroundEstimate:
    """Drive-level result of :func:`estimate_ground`.

    Attributes:
        frames_used / frames_seen: frames with a plane fit / frames given.
        pitch_deg, roll_deg: median correction (:func:`tilt_deg`); pitch_mad_deg, roll_mad_deg: per-frame spread.
        height_m: median camera height above the road the depth sees; recorded_height_m: ``T_base_cam``'s.
        rms_m: median per-frame plane residual.
        T_corrected: (4, 4) :func:`corrected_T_base_cam` of the median up vector; its height is the recorded one
            unless the fitted one differs by more than ``height_tolerance_rel`` (the network's metric scale is
            only that good: it was learnt from a recorded height), then the fitted one.
    """

    frames_used: int
    frames_seen: int
    pitch_deg: float
    roll_deg: float
    pitch_mad_deg: float
    roll_mad_deg: float
    height_m: float
    recorded_height_m: float
    rms_m: float
    T_corrected: np.ndarray

    def T_base_cam_arg(self) -> str:
        """The corrected extrinsics as ``skyeye extract --T-base-cam`` takes them: ``'x y z roll pitch yaw'``
        (metres, radians; ROS roll/pitch/yaw of the optical frame in base_link)."""
        r, p, y = R_to_rpy(self.T_corrected[:3, :3])
        x, yy, z = self.T_corrected[:3, 3]
        return f"{x:.4f} {yy:.4f} {z:.4f} {r:.5f} {p:.5f} {y:.5f}"

    def to_dict(self) -> dict:
        return {"frames_used": self.frames_used, "frames_seen": self.frames_seen,
                "pitch_correction_deg": round(self.pitch_deg, 3), "roll_correction_deg": round(self.roll_deg, 3),
                "pitch_mad_deg": round(self.pitch_mad_deg, 3), "roll_mad_deg": round(self.roll_mad_deg, 3),
                "height_m": round(self.height_m, 4), "recorded_height_m": round(self.recorded_height_m, 4),
                "plane_rms_m": round(self.rms_m, 4), "T_base_cam_corrected": np.round(self.T_corrected, 6).tolist(),
                "T_base_cam_arg": self.T_base_cam_arg()}


def estimate_ground(frames, T_base_cam: np.ndarray, min_m: float = 3.0, max_m: float = 40.0, stride: int = 2,
                    min_points: int = 200, height_tolerance_rel: float = 0.05) -> GroundEstimate | None:
    """Drive-level road plane from ``frames``, an iterable of ``(depth_m (H, W), fv_labels (H, W), K (3, 3))``;
    None when no frame has ``min_points`` road points (after the ``stride``) in ``[min_m, max_m]``.
    ``height_tolerance_rel``: the corrected extrinsics keep the recorded camera height unless the fitted one differs
    by more than this fraction (calibrated drives, shipped network: +0.8 ... +1.4 %)."""
    ups, hs, rms, seen = [], [], [], 0
    for depth_m, labels, K in frames:
        seen += 1
        fit = fit_plane(road_points(depth_m, labels, K, min_m, max_m, stride), min_points)
        if fit is not None:
            ups.append(fit[0])
            hs.append(fit[1])
            rms.append(fit[2])
    if not ups:
        return None
    up = np.median(np.stack(ups), 0)
    up /= np.linalg.norm(up)
    tilts = np.array([tilt_deg(T_base_cam, n) for n in ups])
    pitch, roll = tilt_deg(T_base_cam, up)
    mad = np.median(np.abs(tilts - np.median(tilts, 0)), 0) * 1.4826
    h, h_rec = float(np.median(hs)), float(np.asarray(T_base_cam)[2, 3])
    h_new = h if abs(h / h_rec - 1.0) > height_tolerance_rel else h_rec
    return GroundEstimate(len(ups), seen, pitch, roll, float(mad[0]), float(mad[1]), h, h_rec, float(np.median(rms)),
                          corrected_T_base_cam(T_base_cam, up, h_new))


def estimate_extract_ground(extract_dir, depth: str = "pred", frames=None, every: int = 2) -> GroundEstimate | None:
    """:func:`estimate_ground` over an extract's labelled frames with ``depth_pred/`` (``depth="pred"``) or
    ``depth_gt/`` (``"gt"``), every ``every``-th of ``frames`` (default: all frames), against its manifest's
    ``T_base_cam``.

    Raises:
        InputError: no ``T_base_cam``, or no frame with an FV label and that depth.
    """
    from ..data.extract import Extract
    from ..errors import InputError
    from .geometric import check_extrinsics

    ex = extract_dir if isinstance(extract_dir, Extract) else Extract(extract_dir)
    if depth not in ("pred", "gt"):
        raise InputError(f"depth {depth!r}: expected 'pred' (depth_pred/) or 'gt' (depth_gt/)")
    T = check_extrinsics(ex.T_base_cam, f"{ex.root / 'manifest.json'}: T_base_cam")
    kind = "depth_pred" if depth == "pred" else "depth_gt"
    idx = [f.index for f in ex.frames] if frames is None else list(frames)
    idx = [i for i in idx if ex.frames[i].labelled and bool(ex.frames[i].has.get("fv_semantic", True))
           and ex.path(kind, i).is_file()][:: max(1, int(every))]
    if not idx:
        hint = "run `skyeye predict-depth` first" if depth == "pred" else "the bag had no depth topic"
        raise InputError(f"{ex.root}: no labelled frame has {kind}/ ({hint}); the check needs FV labels and depth")

    def read(i: int):
        d = ex.depth_pred(i) if depth == "pred" else ex.depth_gt(i)
        lab = ex.fv_semantic(i)
        if lab is None:
            raise InputError(f"{ex.path('fv_semantic', i)}: missing or unreadable; expected the FV label of frame {i}")
        if d is None or d.shape != lab.shape:
            raise InputError(f"{ex.path(kind, i)}: depth {None if d is None else d.shape}, expected the FV label's size "
                             f"{lab.shape}")
        return d, lab, ex.K_of(i)

    return estimate_ground((read(i) for i in idx), T)
