"""Monodepth2-style photometric losses with known relative poses (no pose network).

Conventions: images ``(B, 3, H, W)`` float in [0, 1]; depth ``(B, 1, H, W)`` z-depth in metres;
intrinsics ``K (B, 3, 3)`` in pixels of that image (pixel centres at integers, as in
:mod:`skyeye_core.geometry.camera`); ``T_src_tgt (B, 4, 4)`` carries target-camera points into
the source camera (``T_cami_cam0`` with cam0 = target, DESIGN.md section 4). Sampling uses
``grid_sample(align_corners=False)`` with normalised ``x = (2u + 1) / W - 1``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch
import torch.nn.functional as F

from .config import LossConfig

__all__ = [
    "pixel_grid",
    "warp_source",
    "ssim_loss",
    "photometric_error",
    "smoothness_loss",
    "reprojection_losses",
    "automask_min",
    "motion_mask",
    "sweep_error",
    "ground_plane_loss",
    "edge_hinge_loss",
    "depth_loss",
]

_INVALID = 10.0  # photometric error assigned where a warp leaves the source image


def pixel_grid(h: int, w: int, device: torch.device | str | None = None, dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """Homogeneous pixel coordinates ``(3, H*W)`` (u, v, 1), row-major."""
    v, u = torch.meshgrid(torch.arange(h, device=device, dtype=dtype), torch.arange(w, device=device, dtype=dtype), indexing="ij")
    return torch.stack([u.reshape(-1), v.reshape(-1), torch.ones(h * w, device=device, dtype=dtype)])


def warp_source(src: torch.Tensor, depth_tgt: torch.Tensor, K: torch.Tensor, T_src_tgt: torch.Tensor,
                eps: float = 1e-3) -> tuple[torch.Tensor, torch.Tensor]:
    """Resample the source image at the target pixels' projections.

    Every target pixel is back-projected with its depth, moved into the source camera with
    ``T_src_tgt`` and projected with ``K``.

    Returns:
        ``(warped (B, C, H, W), valid (B, 1, H, W) bool)``: valid where the point lies in front of
        the source camera and projects inside the source image.
    """
    b, _, h, w = depth_tgt.shape
    pix = pixel_grid(h, w, depth_tgt.device, depth_tgt.dtype)  # (3, HW)
    rays = torch.linalg.solve(K, pix.unsqueeze(0).expand(b, 3, h * w))  # K^-1 [u v 1]
    p_tgt = rays * depth_tgt.reshape(b, 1, h * w)
    p_src = T_src_tgt[:, :3, :3] @ p_tgt + T_src_tgt[:, :3, 3:4]
    z = p_src[:, 2:3]
    uvw = K @ p_src
    zc = z.clamp(min=eps)
    u = uvw[:, 0:1] / zc
    v = uvw[:, 1:2] / zc
    hs, ws = src.shape[-2:]
    gx = (2.0 * u + 1.0) / ws - 1.0
    gy = (2.0 * v + 1.0) / hs - 1.0
    grid = torch.stack([gx, gy], dim=-1).reshape(b, h, w, 2)
    warped = F.grid_sample(src, grid, mode="bilinear", padding_mode="border", align_corners=False)
    valid = (z > eps) & (gx.abs() <= 1.0) & (gy.abs() <= 1.0)
    return warped, valid.reshape(b, 1, h, w)


def _box3_sum(x: torch.Tensor) -> torch.Tensor:
    r = x[..., :, :-2] + x[..., :, 1:-1] + x[..., :, 2:]
    return r[..., :-2, :] + r[..., 1:-1, :] + r[..., 2:, :]


class _Box3(torch.autograd.Function):
    """3x3 mean of a 1-pixel-padded ``(B, C, H + 2, W + 2)`` -> ``(B, C, H, W)`` by separable sums.

    The gradient of a box filter is the box filter of the zero-padded gradient; spelling it out
    is ~3x faster on CPU than autograd through the slices (and than ``avg_pool2d``).
    """

    @staticmethod
    def forward(ctx, x):
        return _box3_sum(x) / 9.0

    @staticmethod
    def backward(ctx, g):
        return _box3_sum(F.pad(g, (2, 2, 2, 2))) / 9.0


_box3 = _Box3.apply


def ssim_loss(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """``(1 - SSIM) / 2`` per pixel and channel over 3x3 windows (reflection padded), in [0, 1]."""
    c1, c2 = 0.01 ** 2, 0.03 ** 2
    x = F.pad(x, (1, 1, 1, 1), mode="reflect")
    y = F.pad(y, (1, 1, 1, 1), mode="reflect")
    c = x.shape[1]
    stats = _box3(torch.cat([x, y, x * x, y * y, x * y], dim=1))
    mx, my, xx, yy, xy = torch.split(stats, c, dim=1)
    sx = xx - mx * mx
    sy = yy - my * my
    sxy = xy - mx * my
    num = (2 * mx * my + c1) * (2 * sxy + c2)
    den = (mx * mx + my * my + c1) * (sx + sy + c2)
    return ((1 - num / den) / 2).clamp(0, 1)


def photometric_error(pred: torch.Tensor, target: torch.Tensor, ssim_weight: float = 0.85) -> torch.Tensor:
    """``alpha (1 - SSIM) / 2 + (1 - alpha) |pred - target|``, channel mean -> ``(B, 1, H, W)``."""
    l1 = (pred - target).abs().mean(1, keepdim=True)
    if ssim_weight == 0:
        return l1
    return ssim_weight * ssim_loss(pred, target).mean(1, keepdim=True) + (1 - ssim_weight) * l1


def smoothness_loss(disp: torch.Tensor, image: torch.Tensor) -> torch.Tensor:
    """Edge-aware smoothness of the mean-normalised disparity ``(B, 1, h, w)`` against ``image`` (B, 3, h, w)."""
    d = disp / (disp.mean(dim=(2, 3), keepdim=True) + 1e-7)
    dx = (d[..., :, :-1] - d[..., :, 1:]).abs()
    dy = (d[..., :-1, :] - d[..., 1:, :]).abs()
    ix = (image[..., :, :-1] - image[..., :, 1:]).abs().mean(1, keepdim=True)
    iy = (image[..., :-1, :] - image[..., 1:, :]).abs().mean(1, keepdim=True)
    return (dx * torch.exp(-ix)).mean() + (dy * torch.exp(-iy)).mean()


def reprojection_losses(target: torch.Tensor, sources: torch.Tensor, depth: torch.Tensor, K: torch.Tensor,
                        T_src_tgt: torch.Tensor, ssim_weight: float = 0.85) -> torch.Tensor:
    """Photometric error of each source warped into the target: ``(B, S, H, W)``.

    Args:
        target: (B, 3, H, W); sources: (B, S, 3, H, W); depth: (B, 1, H, W) metres;
        K: (B, 3, 3); T_src_tgt: (B, S, 4, 4).
    Pixels whose warp leaves the source image get a large constant error, so the per-pixel
    minimum prefers another source (or the identity term of the auto-mask).
    """
    errs = []
    for s in range(sources.shape[1]):
        warped, valid = warp_source(sources[:, s], depth, K, T_src_tgt[:, s])
        e = photometric_error(warped, target, ssim_weight)
        errs.append(torch.where(valid, e, torch.full_like(e, _INVALID)))
    return torch.cat(errs, dim=1)


def automask_min(identity: torch.Tensor | None, reproj: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Monodepth2's per-pixel minimum with auto-masking: ``(best (B, H, W), ignored (B, H, W) bool)``.

    Args:
        identity: (B, S, H, W) photometric error of the *un-warped* sources (no gradient, plus a tiny noise that
            breaks ties), or None (no auto-masking).
        reproj: (B, S', H, W) error of the warped sources.
    A pixel whose best un-warped error is lower than every warped one (a static scene, the camera standing still,
    an object moving with the camera) is *ignored*: its value is that constant identity error, so it carries no
    gradient (Monodepth2's mask mu = [min warped < min identity], applied the way its reference code does).
    """
    if identity is None:
        best = reproj.min(dim=1).values
        return best, torch.zeros_like(best, dtype=torch.bool)
    best, idx = torch.cat([identity, reproj], dim=1).min(dim=1)
    return best, idx < identity.shape[1]


def motion_mask(warped_err: torch.Tensor, movable: torch.Tensor, ratio: float, floor: float) -> torch.Tensor:
    """The movable-class pixels that violate the static warp: ``(B, 1, H, W)`` bool, True = moving (mask out).

    Rule (``loss.mask_rule: warp``): with ``e`` = the per-pixel minimum over the sources of the photometric error
    of the static warp at the current depth and, with ``loss.motion_sweep``, at a sweep of constant depths
    (:func:`sweep_error`; no gradient), a pixel is moving when it lies in ``movable`` (the
    dilated person / two-wheeler / car / truck region of the FV label), its warp stays inside a source image, and
    ``e > max(floor, ratio * median(e over the image's other in-view pixels))``. A parked vehicle is explained by
    the static warp once its depth is right (the ground-plane/stixel term and the bottom-edge hinge pull it
    there; early in training the whole image is badly explained, so the relative threshold masks little), so it
    is supervised; a moving one stays above the image's level at any depth and stays masked.

    Args:
        warped_err: (B, 1, H, W) best warped error (``>= 10`` where no source sees the pixel).
        movable: (B, 1, H, W) bool.
    """
    e = warped_err.detach()
    seen = e < _INVALID
    out = torch.zeros_like(movable)
    for b in range(e.shape[0]):
        ref = e[b][seen[b] & ~movable[b]]
        if ref.numel() == 0:
            continue
        thr = max(float(floor), float(ratio) * float(ref.median()))
        out[b] = movable[b] & seen[b] & (e[b] > thr)
    return out


def sweep_error(target: torch.Tensor, sources: torch.Tensor, K: torch.Tensor, T_src_tgt: torch.Tensor, count: int,
                near_far_m: tuple[float, float], ssim_weight: float = 0.85) -> torch.Tensor:
    """Lowest static-warp error any of ``count`` constant depths reaches: ``(B, 1, H, W)``, no gradient.

    The depths are evenly spaced in inverse depth from ``1 / far`` to ``1 / near`` (both included); per depth the
    minimum over the sources. Shapes as :func:`reprojection_losses`.
    """
    b, _, h, w = target.shape
    inv = torch.linspace(1.0 / near_far_m[1], 1.0 / near_far_m[0], count, dtype=torch.float64)
    best = None
    with torch.no_grad():
        for d in (1.0 / inv).tolist():
            depth = target.new_full((b, 1, h, w), d)
            e = reprojection_losses(target, sources, depth, K, T_src_tgt, ssim_weight).min(dim=1, keepdim=True).values
            best = e if best is None else torch.minimum(best, e)
    return best


def _scale_K(K: torch.Tensor, f: float) -> torch.Tensor:
    """Intrinsics (B, 3, 3) of an image resized by ``f`` (pixel-centre aware, as skyeye_core.geometry.scale_intrinsics)."""
    out = K.clone()
    out[:, 0, 0] = K[:, 0, 0] * f
    out[:, 1, 1] = K[:, 1, 1] * f
    out[:, 0, 2] = (K[:, 0, 2] + 0.5) * f - 0.5
    out[:, 1, 2] = (K[:, 1, 2] + 0.5) * f - 0.5
    return out


def _identity(target: torch.Tensor, sources: torch.Tensor, ssim_weight: float) -> torch.Tensor:
    with torch.no_grad():
        e = torch.cat([photometric_error(sources[:, s], target, ssim_weight) for s in range(sources.shape[1])], 1)
        return e + torch.randn_like(e) * 1e-5


def _resize_mask(mask: torch.Tensor, hw: tuple[int, int]) -> torch.Tensor:
    """(B, 1, H, W) bool -> (B, 1, h, w) bool: a coarse pixel counts only if it is wholly inside the mask."""
    if tuple(mask.shape[-2:]) == tuple(hw):
        return mask
    return F.interpolate(mask.float(), size=hw, mode="area") > 0.999


def _resize_depth(depth: torch.Tensor, hw: tuple[int, int]) -> torch.Tensor:
    """(B, 1, H, W) metres (0 = none) -> (B, 1, h, w) by nearest neighbour."""
    if tuple(depth.shape[-2:]) == tuple(hw):
        return depth
    return F.interpolate(depth, size=hw, mode="nearest")


def ground_plane_loss(depth_m: torch.Tensor, geo_m: torch.Tensor) -> torch.Tensor:
    """Mean ``|log depth - log geo|`` over the pixels with geometric depth (``geo_m > 0``); 0 when there is none.

    Args:
        depth_m: (B, 1, h, w) predicted metres; geo_m: (B, 1, h, w) geometric depth (ground plane / stixels).
    """
    has = geo_m > 0
    if not bool(has.any()):
        return depth_m.new_zeros(())
    return (torch.log(depth_m[has].clamp_min(1e-3)) - torch.log(geo_m[has])).abs().mean()


def edge_hinge_loss(depth_m: torch.Tensor, bound_m: torch.Tensor, margin: float = 0.0,
                    band_rel: float = 0.3) -> torch.Tensor:
    """Mean hinge over the pixels with a bound (``bound_m != 0``); 0 when there is none.

    ``bound_m > 0`` is an upper bound: ``relu(log depth - log(bound (1 + margin)))``, zero (and no gradient) for a
    depth nearer than the bound, the ``log`` of the excess beyond it (descent pulls the depth nearer). ``bound_m < 0``
    is a band from ``b = -bound_m`` to ``b (1 + band_rel)``: ``relu(log b - log depth) + relu(log depth -
    log(b (1 + band_rel)))`` (a car roof: behind the face its stixel places, by less than a car's length).

    Args:
        depth_m: (B, 1, h, w) predicted metres; bound_m: (B, 1, h, w) bounds in metres
            (:func:`skyeye_core.depth.geometric.bottom_edge_bound`, crowns, roofs), 0 = none.
    """
    up, band = bound_m > 0, bound_m < 0
    n = int(up.sum()) + int(band.sum())
    if not n:
        return depth_m.new_zeros(())
    total = depth_m.new_zeros(())
    if bool(up.any()):
        lim = torch.log(bound_m[up] * (1.0 + margin))
        total = total + F.relu(torch.log(depth_m[up].clamp_min(1e-3)) - lim).sum()
    if bool(band.any()):
        lo = torch.log(-bound_m[band])
        ld = torch.log(depth_m[band].clamp_min(1e-3))
        total = total + (F.relu(lo - ld) + F.relu(ld - lo - math.log1p(band_rel))).sum()
    return total / n


def depth_loss(sig: dict[int, torch.Tensor], to_depth: Callable[[torch.Tensor], torch.Tensor], target: torch.Tensor, sources: torch.Tensor, K: torch.Tensor,
               T_src_tgt: torch.Tensor, cfg: LossConfig, *, photo_mask: torch.Tensor | None = None,
               geo_depth: torch.Tensor | None = None, movable: torch.Tensor | None = None,
               edge_bound: torch.Tensor | None = None) -> tuple[torch.Tensor, dict[str, float]]:
    """The multi-scale self-supervised objective.

    With ``cfg.full_res_scales`` (Monodepth2) each scale's sigmoid disparity is upsampled to full
    resolution; otherwise (cheaper) each scale is scored at its own resolution against
    area-downsampled images with scaled intrinsics. The disparity is turned into metres with
    ``to_depth`` and used to warp every source; the per-pixel minimum over the sources (and, with
    auto-masking, over the un-warped sources plus a tiny noise) is averaged; edge-aware
    smoothness at the scale's own resolution is added with weight ``smoothness_weight / 2^scale``.
    Returns ``(loss, stats)`` with stats ``photometric``, ``smoothness``, ``automask_frac`` (share of pixels
    where a static source won), ``ground``, ``edge_hinge`` and ``moving_frac`` (share of pixels masked as moving).

    Args:
        sig: {scale: (B, 1, H / 2^s, W / 2^s)} sigmoid disparities.
        cfg: a :class:`skyeye_core.depth.config.LossConfig`.
        photo_mask: (B, 1, H, W) bool, pixels that may enter the photometric term; None = all.
        geo_depth: (B, 1, H, W) geometric depth in metres (0 = none); with ``cfg.ground_weight > 0`` adds
            ``ground_weight * ground_plane_loss`` at every scale.
        movable: (B, 1, H, W) bool, the movable-class region (the semantic mask). ``cfg.mask_rule`` ``class``
            leaves all of it out of the photometric term, ``warp`` only its pixels that :func:`motion_mask` finds
            moving at the full scale (decided once, applied at every scale).
        edge_bound: (B, 1, H, W) bounds in metres: > 0 an upper bound (bottom edge, crowns), < 0 minus the lower
            end of a band (car roofs), 0 = none; with ``cfg.edge_hinge_weight > 0`` adds ``edge_hinge_weight *
            edge_hinge_loss`` at every scale (one mean over all bounded pixels of both kinds).
    """
    h, w = target.shape[-2:]
    full_identity = _identity(target, sources, cfg.ssim_weight) if cfg.automask else None
    total = target.new_zeros(())
    photo_sum, smooth_sum, masked, ground_sum, hinge_sum, moving_frac = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    keep = photo_mask
    if movable is not None and cfg.mask_rule == "class":
        keep = ~movable if keep is None else keep & ~movable
        movable = None
    for scale in sorted(sig):  # full scale first: the motion mask is decided there
        s = sig[scale]
        img_s = target if s.shape[-2:] == (h, w) else F.interpolate(target, size=s.shape[-2:], mode="area")
        if cfg.full_res_scales or s.shape[-2:] == (h, w):
            disp, tgt, src, Ks, identity = s, target, sources, K, full_identity
            if s.shape[-2:] != (h, w):
                disp = F.interpolate(s, size=(h, w), mode="bilinear", align_corners=False)
        else:
            hs, ws = s.shape[-2:]
            disp, tgt = s, img_s
            b, n = sources.shape[:2]
            src = F.interpolate(sources.flatten(0, 1), size=(hs, ws), mode="area").unflatten(0, (b, n))
            Ks = _scale_K(K, ws / w)
            identity = _identity(tgt, src, cfg.ssim_weight) if cfg.automask else None
        reproj = reprojection_losses(tgt, src, to_depth(disp), Ks, T_src_tgt, cfg.ssim_weight)
        if movable is not None and tuple(reproj.shape[-2:]) == tuple(movable.shape[-2:]):
            err = reproj.detach().min(dim=1, keepdim=True).values
            if cfg.motion_sweep > 0:
                err = torch.minimum(err, sweep_error(tgt, src, Ks, T_src_tgt, cfg.motion_sweep, cfg.motion_sweep_m,
                                                     cfg.ssim_weight))
            moving = motion_mask(err, movable, cfg.motion_ratio, cfg.motion_floor)
            moving_frac = float(moving.float().mean())
            keep = ~moving if keep is None else keep & ~moving
            movable = None
        if not cfg.min_reprojection:
            reproj = reproj.mean(1, keepdim=True)
        best, ignored = automask_min(identity, reproj)
        masked += float(ignored.float().mean())
        if keep is not None:
            m = _resize_mask(keep, tuple(best.shape[-2:]))[:, 0]
            photo = (best * m).sum() / m.sum().clamp_min(1)
        else:
            photo = best.mean()
        smooth = smoothness_loss(s, img_s)
        total = total + photo + cfg.smoothness_weight * smooth / (2 ** scale)
        if geo_depth is not None and cfg.ground_weight > 0:
            g = ground_plane_loss(to_depth(s), _resize_depth(geo_depth, tuple(s.shape[-2:])))
            total = total + cfg.ground_weight * g
            ground_sum += float(g.detach())
        if edge_bound is not None and cfg.edge_hinge_weight > 0:
            eh = edge_hinge_loss(to_depth(s), _resize_depth(edge_bound, tuple(s.shape[-2:])), cfg.edge_hinge_margin,
                                 cfg.roof_band_rel)
            total = total + cfg.edge_hinge_weight * eh
            hinge_sum += float(eh.detach())
        photo_sum += float(photo.detach())
        smooth_sum += float(smooth.detach())
    n = len(sig)
    return total / n, {"photometric": photo_sum / n, "smoothness": smooth_sum / n, "automask_frac": masked / n,
                       "ground": ground_sum / n, "edge_hinge": hinge_sum / n, "moving_frac": moving_frac}
