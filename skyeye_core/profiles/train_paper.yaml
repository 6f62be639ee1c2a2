# skyeye train defaults for the "paper" profile: the paper's recipe (skyeye-reference.md 3.4, 4, 9):
# SGD momentum 0.9, wd 1e-4, batch 3 per GPU (12 on 4 GPUs), 20 epochs, LR x0.5 at 75 %, x0.2 at 90 %,
# stage 1 LR 0.005, stage 2 LR 0.001, all six offsets at full FV resolution, flip + colour jitter.
steps: 0
epochs: 20.0
scale_epochs_with_percent: true
batch_size: 3
lr: 0.005
lr_explicit: 0.001
momentum: 0.9
nesterov: false
weight_decay: 0.0001
milestones: [0.75, 0.9]
gammas: [0.5, 0.2]
ohem: 0.25
ohem_count_ignored: false
implicit_weights: [1.0, 0.84, 0.68, 0.52, 0.36, 0.2]
implicit_offsets_per_step: 0
fv_loss_stride: 1
fv_render: direct
flip: true
brightness: 0.2
contrast: 0.2
saturation: 0.2
train_image_wh: null
precision: auto
channels_last: true
num_threads: 0
num_workers: 2
device: auto
seed: 42
log_every: 20
checkpoint_every: 1000
keep_checkpoints: 3
time_limit_min: null
stop_at_step: 0
val_every: 2000
val_frames: 40
val_labels: auto
early_stop_patience: 0
early_stop_min_delta: 0.0
