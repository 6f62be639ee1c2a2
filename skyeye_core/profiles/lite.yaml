# SkyEye "lite" profile: sized for CPU (train on 2 cores in minutes; <= 100 ms/frame through
# ONNX Runtime on 2 cores). Same design and geometry fixes as "paper", smaller everything:
# 704x192 input, LITE_GRID (48 x 17 x 44 voxels of 1.19 m), BEV 352 x 384 cells of 0.149 m.
name: lite
image_wh: [704, 192]
grid: lite
camera_height_m: 1.55
encoder:
  backbone: mobilenet_v3_large
  backbone_weights: null
  neck_channels: 64
  fusion_channels: 32         # feat_wide = 128 channels
  out_channels: 32            # feat_fused, the lifted feature (>= 32: see conv3d_channels)
  use_dpc: true
lifting:
  depth_bins: 44              # one bin per 1.19 m voxel slice
  depth_hidden: 64
  conv3d_channels: [32, 32]   # V0: (B, 32, 44, 17, 48). Not fewer: torch runs Conv3d through oneDNN only
                              # with >= 32 input channels (24 falls back to slow_conv3d, 6x slower to train)
  sampler: separable          # factorised bilinear lookup (same numbers as grid_sample, faster on CPU)
fv_head:
  num_classes: 10
  depth_samples: 0            # grid.num_z = 44
bev_head:
  num_classes: 8
  kernel_size: 1
geometry:
  depth_bin_indexing: metric
  voxel_points: centres
  align_corners: false
  feature_stride_scaling: pixel_centre
  warp_pivot: camera
