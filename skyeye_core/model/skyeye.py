"""SkyEyeNet: the assembly of encoder, depth distribution, lifting, 3-D refinement, FV and BEV heads.

    net = SkyEyeNet(load_profile("lite"))
    out = net(image, K)                     # image (B, 3, H, W) RGB in [0, 1]; K (B, 3, 3) in image pixels
    out.bev_logits                          # (B, 8, *grid.bev_shape_zx), tensor view
    out.fv_logits                           # (B, 10, H, W)

Stage 1 (implicit supervision) warps ``V0`` to later frames and reads only the FV head::

    lifted = net.lift(image, K)
    for T_cami_cam0 in poses:
        V_i = warp_voxels(lifted.voxels, T_cami_cam0, net.grid, pivot=net.cfg.geometry.warp_pivot)
        fv_i = net.fv_logits(V_i, lifted, out_hw=label_hw)

No ``.cuda()`` anywhere: the device follows the module and its inputs.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from .bev_head import BevHead
from .config import ModelConfig
from .encoder import Encoder
from .fv_head import FvHead
from .lifting import DepthHead, VoxelLifting, VoxelRefine
from .sampling import scale_intrinsics_t

__all__ = ["SkyEyeOutput", "Lifted", "SkyEyeNet", "HEADS", "calibrate_batchnorm", "recalibrate_batchnorm"]

HEADS = ("fv", "bev")


@dataclass
class Lifted:
    """What :meth:`SkyEyeNet.lift` returns.

    Attributes:
        voxels: ``V0 (B, C, Z, Y, X)``.
        depth_probs: ``(B, D, Hf, Wf)`` softmax depth distribution.
        K_feat: ``(B, 3, 3)`` intrinsics of the lifted feature map (stride 8, or rows at 4 with ``lift_stride_v``).
        feat_hw: ``(Hf, Wf)``.
        image_hw: ``(H, W)`` of the input image.
        R_cam_grid: the camera-from-grid rotation used (None = identity).
    """

    voxels: torch.Tensor
    depth_probs: torch.Tensor
    K_feat: torch.Tensor
    feat_hw: tuple[int, int]
    image_hw: tuple[int, int]
    R_cam_grid: torch.Tensor | None = None


@dataclass
class SkyEyeOutput:
    """Outputs of one forward pass (heads that were not asked for are None).

    Attributes:
        fv_logits: ``(B, 10, H, W)`` FV logits of the unwarped grid (H, W = image or ``fv_size``).
        bev_logits: ``(B, 8, Z_bev, X_bev)`` BEV logits, tensor view.
        depth_probs: ``(B, D, Hf, Wf)`` depth distribution.
        voxels: ``V0 (B, C, Z, Y, X)``.
    """

    fv_logits: torch.Tensor | None
    bev_logits: torch.Tensor | None
    depth_probs: torch.Tensor
    voxels: torch.Tensor


class SkyEyeNet(nn.Module):
    """The SkyEye network of one profile (see module docstring)."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.grid = cfg.grid
        self.encoder = Encoder(cfg.encoder)
        lc = cfg.lifting
        self.depth_head = DepthHead(self.encoder.wide_channels, lc.depth_hidden, lc.depth_bins,
                                    self.encoder.fine_channels)
        self.lifting = VoxelLifting(cfg.grid, lc.depth_bins, cfg.geometry, lc.sampler)
        self.refine = VoxelRefine(self.encoder.out_channels, lc.conv3d_channels)
        vc = lc.voxel_channels_for(self.encoder.out_channels)
        self.fv_head = FvHead(cfg.grid, vc, cfg.fv_head.num_classes, cfg.fv_depth_samples)
        self.bev_head = BevHead(cfg.grid, vc, cfg.bev_head.num_classes, cfg.bev_head.kernel_size, cfg.bev_head.decoder,
                                cfg.bev_head.context)

    @staticmethod
    def feature_intrinsics(K: torch.Tensor, image_hw: tuple[int, int], feat_hw: tuple[int, int]) -> torch.Tensor:
        """Intrinsics of the feature map: ``scale_intrinsics`` semantics with the actual size ratio."""
        return scale_intrinsics_t(K, feat_hw[1] / image_hw[1], feat_hw[0] / image_hw[0])

    def lift(self, image: torch.Tensor, K: torch.Tensor, R_cam_grid: torch.Tensor | None = None) -> Lifted:
        """Image -> ``V0``.

        Args:
            image: ``(B, 3, H, W)`` float RGB in [0, 1].
            K: ``(B, 3, 3)`` intrinsics in pixels of ``image``.
            R_cam_grid: optional ``(B, 3, 3)`` camera-from-grid rotation (pitch/roll levelling).
        """
        if image.dim() != 4 or image.shape[1] != 3:
            raise ValueError(f"image: expected (B, 3, H, W), got {tuple(image.shape)}")
        if K.shape[-2:] != (3, 3) or K.shape[0] != image.shape[0]:
            raise ValueError(f"K: expected ({image.shape[0]}, 3, 3), got {tuple(K.shape)}")
        feat, wide, fine = self.encoder(image)
        image_hw = (image.shape[-2], image.shape[-1])
        feat_hw = (feat.shape[-2], feat.shape[-1])
        K_feat = self.feature_intrinsics(K.to(feat.dtype), image_hw, feat_hw)
        depth_probs = torch.softmax(self.depth_head(wide, fine), dim=1)
        voxels = self.refine(self.lifting(feat, depth_probs, K_feat, R_cam_grid))
        return Lifted(voxels, depth_probs, K_feat, feat_hw, image_hw, R_cam_grid)

    def fv_logits(self, voxels: torch.Tensor, lifted: Lifted, out_hw: tuple[int, int] | None = None) -> torch.Tensor:
        """FV logits ``(B, 10, *out_hw)`` of ``voxels`` (V0 or a warped grid) seen with ``lifted``'s camera."""
        hw = lifted.image_hw if out_hw is None else out_hw
        return self.fv_head(voxels, lifted.K_feat, lifted.feat_hw, hw, lifted.R_cam_grid)

    def fv_logits_moved(self, voxels: torch.Tensor, lifted: Lifted, T_cami_cam0: torch.Tensor,
                        out_hw: tuple[int, int] | None = None) -> torch.Tensor:
        """FV logits ``(B, S, 10, *out_hw)`` of S later frames rendered from ``V0`` directly.

        ``T_cami_cam0 (B, S, 4, 4)`` as for :func:`~skyeye_core.model.warp.warp_voxels`; equals
        ``fv_logits(warp_voxels(V0, T), lifted, out_hw)`` up to the second interpolation (tested).
        """
        T = torch.linalg.inv(T_cami_cam0.to(torch.float64)).to(voxels.dtype)
        hw = lifted.image_hw if out_hw is None else out_hw
        return self.fv_head.render_moved(voxels, lifted.K_feat, lifted.feat_hw, T, hw, lifted.R_cam_grid)

    def bev_logits(self, voxels: torch.Tensor) -> torch.Tensor:
        """BEV logits ``(B, 8, *grid.bev_shape_zx)``."""
        return self.bev_head(voxels)

    def forward(self, image: torch.Tensor, K: torch.Tensor, R_cam_grid: torch.Tensor | None = None,
                heads: tuple[str, ...] = HEADS, fv_size: tuple[int, int] | None = None) -> SkyEyeOutput:
        """Run the network; ``heads`` picks which of ``fv``/``bev`` to evaluate."""
        unknown = set(heads) - set(HEADS)
        if unknown:
            raise ValueError(f"heads: unknown {sorted(unknown)}; expected a subset of {HEADS}")
        lifted = self.lift(image, K, R_cam_grid)
        fv = self.fv_logits(lifted.voxels, lifted, fv_size) if "fv" in heads else None
        bev = self.bev_logits(lifted.voxels) if "bev" in heads else None
        return SkyEyeOutput(fv_logits=fv, bev_logits=bev, depth_probs=lifted.depth_probs, voxels=lifted.voxels)


@torch.no_grad()
def calibrate_batchnorm(net: SkyEyeNet, image: torch.Tensor, K: torch.Tensor) -> SkyEyeNet:
    """Set every BatchNorm's running statistics from one train-mode pass over ``image`` (B >= 2).

    A randomly initialised network in eval mode has running statistics (0, 1) that do not
    match its activations (they shrink towards 0 layer by layer), so its outputs are
    degenerate ties. Calibrating gives an untrained but well-conditioned network for export
    and timing (``skyeye export --random-init``). Weights are untouched; returns ``net`` in eval mode.
    """
    return recalibrate_batchnorm(net, [(image, K)])


@torch.no_grad()
def recalibrate_batchnorm(net: SkyEyeNet, batches) -> SkyEyeNet:
    """Replace every BatchNorm's running statistics by their plain average over ``batches`` ("precise BN").

    Args:
        net: the network (weights untouched).
        batches: iterable of ``(image (B, 3, H, W) in [0, 1], K (B, 3, 3))`` train-mode passes, B >= 2.
    Returns:
        ``net`` in eval mode.

    Why training needs it: torchvision's MobileNetV3 BatchNorms use momentum 0.01, so after a few hundred steps from
    random weights the running statistics still carry the huge activations of the first steps. In eval mode (export,
    evaluation) the encoder's features then shrink to nearly the same vector for every image: measured on a
    500-step lite run, the mean feature difference between two frames was 0.015 in eval mode against 1.19 in train
    mode, and the BEV head predicted one class everywhere. Averaging the statistics of the final weights over a few
    dozen training images fixes eval mode without touching the weights.
    """
    norms = [m for m in net.modules() if isinstance(m, nn.modules.batchnorm._BatchNorm)]
    momenta = [m.momentum for m in norms]
    for m in norms:
        m.reset_running_stats()
        m.momentum = None  # cumulative average over all passes
    net.train()
    try:
        for image, K in batches:
            net(image, K, heads=HEADS)
    finally:
        for m, mom in zip(norms, momenta):
            m.momentum = mom
        net.eval()
    return net
