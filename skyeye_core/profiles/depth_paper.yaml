# Self-supervised metric depth, "paper" (skyeye-reference.md 7.1): EfficientNet-B3 encoder with
# the EfficientPS fusion, Monodepth2 decoder (3 upsampling stages), Monodepth2 defaults
# (frames +-1, 0.85 SSIM + 0.15 L1, min reprojection, auto-mask, smoothness 1e-3, Adam 1e-4,
# 20 epochs, decay x0.1 at 75 %). Meant for a GPU.
name: depth_paper
image_wh: [1408, 384]
min_depth_m: 0.1
max_depth_m: 80.0
init_depth_m: 10.0
encoder:
  backbone: efficientnet_b3
  backbone_weights: null
  neck_channels: 160
  fusion_channels: 128
  out_channels: 128
  use_dpc: true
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
  full_res_scales: true
augment:
  flip: true
  colour_jitter: 0.2
train:
  steps: 0
  epochs: 20
  batch_size: 12
  lr: 0.0001
  lr_decay: 0.1
  lr_decay_at: 0.75
  weight_decay: 0.0
  checkpoint_every: 1000
  log_every: 50
  num_threads: 0
  seed: 0
