"""``simulate_drive``: the ego drives its planned route at 10 Hz and every frame is rendered.

Camera rig: KITTI-360-like intrinsics (fx = fy = 552.554, cx = 682.049, cy = 238.770 at
1408 x 376) scaled to the requested size with ``scale_intrinsics``; the optical frame sits
``camera_height_m`` (1.55 m) above the ground and ``camera_forward_m`` ahead of ``base_link``
(which is on the ground, x forward, z up). ``pitch_deg`` > 0 tilts the camera down.

Odometry: ``T_odom_base`` is the true pose unless the drive config asks for noise; then the
reported pose integrates noisy frame-to-frame increments (drift like wheel odometry) while the
renderer keeps using the true pose (``T_odom_base_true``).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..errors import InputError
from ..geometry import PAPER_GRID, R_BASE_CAM_OPTICAL, GridSpec, inv_T, make_K, make_T, rpy_to_R, scale_intrinsics
from .config import SimConfig
from .render import render_frame
from .world import World, generate_world

__all__ = ["KITTI360_K", "KITTI360_WH", "camera_K", "make_T_base_cam", "SimFrame", "Drive", "simulate_drive", "check_image_wh"]

KITTI360_WH = (1408, 376)
KITTI360_K = make_K(552.554, 552.554, 682.049, 238.770)
_MAX_ASPECT_CHANGE = 1.5  # allowed ratio between the x and y scale factors
_MAX_SIDE = 8192
_MIN_SIDE = 8


def check_image_wh(image_wh: tuple[int, int] | list[int]) -> tuple[int, int]:
    """Validate an image size (W, H) against what the KITTI-360 intrinsics scaling supports."""
    try:
        w, h = (int(v) for v in image_wh)
    except (TypeError, ValueError):
        raise InputError(f"size: expected (W, H) integers, got {image_wh!r}") from None
    if not (_MIN_SIDE <= w <= _MAX_SIDE and _MIN_SIDE <= h <= _MAX_SIDE):
        raise InputError(f"size: {w}x{h} is outside {_MIN_SIDE}..{_MAX_SIDE} pixels per side")
    sx, sy = w / KITTI360_WH[0], h / KITTI360_WH[1]
    if max(sx / sy, sy / sx) > _MAX_ASPECT_CHANGE:
        raise InputError(f"size: {w}x{h} changes the 1408x376 aspect ratio by {max(sx / sy, sy / sx):.2f}x "
                         f"(at most {_MAX_ASPECT_CHANGE}x; pixels would be far from square)")
    return w, h


def camera_K(image_wh: tuple[int, int]) -> np.ndarray:
    """Intrinsics (3, 3) of the simulated camera at image size (W, H)."""
    w, h = check_image_wh(image_wh)
    return scale_intrinsics(KITTI360_K, w / KITTI360_WH[0], h / KITTI360_WH[1])


def make_T_base_cam(pitch_deg: float = 0.0, height_m: float = 1.55, forward_m: float = 1.2) -> np.ndarray:
    """``T_base_cam`` (4, 4): the optical frame in base_link, pitched down by ``pitch_deg``."""
    if not np.isfinite(pitch_deg) or abs(pitch_deg) > 45.0:
        raise InputError(f"pitch_deg: expected a finite angle within +-45 degrees, got {pitch_deg}")
    R = rpy_to_R(0.0, np.deg2rad(pitch_deg), 0.0) @ R_BASE_CAM_OPTICAL
    return make_T(R, [forward_m, 0.0, height_m])


@dataclass
class SimFrame:
    """One frame of a drive (arrays as in :class:`skyeye_core.sim.render.RenderedFrame`)."""

    index: int
    stamp_ns: int
    T_odom_base: np.ndarray  # reported odometry (noisy if configured)
    rgb: np.ndarray
    fv_labels: np.ndarray
    depth_m: np.ndarray
    bev_gt: np.ndarray
    T_odom_base_true: np.ndarray = field(repr=False, default=None)
    twist_linear: np.ndarray = field(repr=False, default=None)  # (3,) m/s in base_link
    twist_angular: np.ndarray = field(repr=False, default=None)  # (3,) rad/s in base_link


@dataclass
class Drive:
    """A simulated drive: rig, poses and a lazy frame iterator (``frames()``)."""

    world: World
    num_frames: int
    image_wh: tuple[int, int]
    K: np.ndarray
    T_base_cam: np.ndarray
    grid: GridSpec
    stamps_ns: np.ndarray
    T_odom_base_true: np.ndarray  # (N, 4, 4)
    T_odom_base: np.ndarray  # (N, 4, 4) reported
    twist: np.ndarray  # (N, 2): forward speed m/s, yaw rate rad/s

    @property
    def camera_height_m(self) -> float:
        return float(self.T_base_cam[2, 3])

    def T_odom_cam(self, i: int) -> np.ndarray:
        """True camera pose of frame ``i``."""
        return self.T_odom_base_true[i] @ self.T_base_cam

    def render(self, i: int) -> SimFrame:
        t_s = i / self.world.config.drive.rate_hz
        fr = render_frame(self.world, self.T_odom_cam(i), self.K, self.image_wh, t_s, self.grid)
        v, w = self.twist[i]
        return SimFrame(i, int(self.stamps_ns[i]), self.T_odom_base[i].copy(), fr.rgb, fr.fv_labels, fr.depth_m, fr.bev_gt,
                        self.T_odom_base_true[i].copy(), np.array([v, 0.0, 0.0]), np.array([0.0, 0.0, w]))

    def frames(self) -> Iterator[SimFrame]:
        for i in range(self.num_frames):
            yield self.render(i)


def _pose(xy: np.ndarray, yaw: float) -> np.ndarray:
    return make_T(rpy_to_R(0.0, 0.0, yaw), [xy[0], xy[1], 0.0])


def simulate_drive(seed: int, num_frames: int, image_wh: tuple[int, int], pitch_deg: float = 0.0, config: SimConfig | None = None,
                   world: World | None = None, grid: GridSpec = PAPER_GRID) -> Drive:
    """Plan a drive of ``num_frames`` frames at ``config.drive.rate_hz`` through the town of ``seed``.

    Frames render lazily (``Drive.frames()``), so the memory use does not grow with the length.
    Pass ``world`` to reuse an already generated town (it must come from the same seed/config).
    """
    if isinstance(num_frames, bool) or not isinstance(num_frames, (int, np.integer)) or num_frames <= 0:
        raise InputError(f"frames: expected a positive integer, got {num_frames!r}")
    wh = check_image_wh(image_wh)
    cfg = config or (world.config if world is not None else SimConfig())
    world = world or generate_world(seed, cfg)
    if world.seed != seed:
        raise InputError(f"world: generated for seed {world.seed}, not {seed}")
    dcfg = cfg.drive
    max_frames = int(np.floor(world.ego.duration_s * dcfg.rate_hz)) + 1
    if num_frames > max_frames:
        raise InputError(f"frames: {num_frames} exceeds the world horizon of {max_frames} frames "
                         f"(population.horizon_s = {cfg.population.horizon_s})")
    t = np.arange(num_frames) / dcfg.rate_hz
    xy, yaw = world.ego.pose_at(t)
    T_true = np.stack([_pose(xy[i], yaw[i]) for i in range(num_frames)])
    # Twist from central differences of the true poses (base frame).
    xy_n, yaw_n = world.ego.pose_at(t + 0.01)
    xy_p, yaw_p = world.ego.pose_at(np.maximum(t - 0.01, 0.0))
    dt = np.where(t > 0, 0.02, 0.01)
    speed = np.linalg.norm(xy_n - xy_p, axis=1) / dt
    yaw_rate = np.angle(np.exp(1j * (yaw_n - yaw_p))) / dt
    T_rep = T_true.copy()
    if dcfg.odom_noise_trans_m > 0 or dcfg.odom_noise_yaw_deg > 0:
        rng = np.random.default_rng([int(seed), 0x0D0])
        for i in range(1, num_frames):
            inc = inv_T(T_true[i - 1]) @ T_true[i]
            nx, ny = rng.normal(0.0, dcfg.odom_noise_trans_m, 2)
            nyaw = np.deg2rad(rng.normal(0.0, dcfg.odom_noise_yaw_deg))
            noise = make_T(rpy_to_R(0.0, 0.0, nyaw), [nx, ny, 0.0])
            T_rep[i] = T_rep[i - 1] @ inc @ noise
    stamps = dcfg.start_time_ns + np.round(t * 1e9).astype(np.int64)
    T_bc = make_T_base_cam(pitch_deg, dcfg.camera_height_m, dcfg.camera_forward_m)
    return Drive(world, int(num_frames), wh, camera_K(wh), T_bc, grid, stamps, T_true, T_rep, np.stack([speed, yaw_rate], 1))


def with_config(cfg: SimConfig, **drive_overrides: Any) -> SimConfig:
    """Copy of ``cfg`` with DriveConfig fields replaced (e.g. odometry noise)."""
    return replace(cfg, drive=replace(cfg.drive, **drive_overrides))
