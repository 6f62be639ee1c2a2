# SkyEye "paper" profile: the paper's design (skyeye-reference.md sections 1-2) with the official
# code's geometry bugs fixed (see docs/model.md). 1408x384 input, PAPER_GRID (96 x 34 x 88 voxels
# of 0.595 m), BEV 704 x 768 cells. Budget: <= 14.6 M params, <= 220 GMAC.
name: paper
image_wh: [1408, 384]
grid: paper
camera_height_m: 1.55
encoder:
  backbone: efficientnet_b3
  backbone_weights: null      # a local torchvision state dict (.pth); null = random (Kaiming) init
  neck_channels: 160          # BiFPN width of EfficientDet-D3
  fusion_channels: 128        # feat_wide = 4 x 128 = 512 (F512)
  out_channels: 128           # feat_fused (F128), the lifted feature
  use_dpc: true
lifting:
  depth_bins: 88              # bins over the grid z range: one per 0.595 m voxel slice
  depth_hidden: 256
  conv3d_channels: [64, 64]   # V0: (B, 64, 88, 34, 96)
  sampler: grid_sample
fv_head:
  num_classes: 10
  depth_samples: 0            # 0 = grid.num_z (88) samples per frustum ray
bev_head:
  num_classes: 8
  kernel_size: 1
geometry:
  depth_bin_indexing: metric  # official: z_m / (D - 1) (bins ~0.99 m wide, 35 of 88 unused)
  voxel_points: centres       # official: min corners (half-voxel shift)
  align_corners: false        # official: mixed align_corners / (W - 1) normalisation
  feature_stride_scaling: pixel_centre  # scale_intrinsics semantics at the feature stride
  warp_pivot: camera          # official: rotation about voxel (0, 0, 0)
