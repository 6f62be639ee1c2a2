# Self-supervised metric depth, "lite": sized for 2 CPU cores (~1.1 CPU-s per step of 6 -> 1200 steps in ~20-25 min idle).
# Input 352x96 = half of the 704x192 lite image (same aspect); predictions are upsampled to the
# extract's image size. Backbone from random init (nothing is downloaded).
name: depth_lite
image_wh: [352, 96]
min_depth_m: 0.1
max_depth_m: 80.0
init_depth_m: 10.0
encoder:
  backbone: mobilenet_v3_large
  backbone_weights: null       # a local torchvision state dict speeds training up a lot
  neck_channels: 48
  fusion_channels: 32
  out_channels: 64
  use_dpc: false
decoder:
  channels: [64, 32, 16]
  skips: true
  scales: [0, 1, 2]
loss:
  source_offsets: [-1, 1]
  ssim_weight: 0.85
  smoothness_weight: 0.001
  automask: true
  min_reprojection: true
  full_res_scales: false      # each scale at its own resolution: about half the loss cost on CPU
  semantic_mask: true         # person / two-wheeler / car / truck pixels (FV labels) out of the photometric term
  mask_dilate_px: 1
  ground_weight: 0.5          # |log d - log d_geo| on pixels with geometric depth (ground plane from T_base_cam)
  ground_classes: geometric   # flat classes and the vertical ones standing on them (stixels); flat = plane only
augment:
  flip: true
  colour_jitter: 0.2
train:
  steps: 1200
  batch_size: 6
  lr: 0.0003
  lr_decay: 0.1
  lr_decay_at: 0.8
  weight_decay: 0.0
  checkpoint_every: 250
  log_every: 25
  num_threads: 2
  seed: 0
