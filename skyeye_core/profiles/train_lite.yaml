# skyeye train defaults for the "lite" profile (CPU: a 2-core box trains both stages in minutes to
# hours). Every field is a TrainConfig field (skyeye_core/train/config.py); docs/training.md explains
# each deviation from the paper's recipe (train_paper.yaml).
steps: 0                      # 0 = epochs x samples / batch
epochs: 4.0                   # at 100 % of the labels (scaled by the Table 2 protocol for --percent)
scale_epochs_with_percent: true
batch_size: 4
lr: 0.001                     # AdamW (paper: SGD 0.005; see docs/training.md "Optimizer")
lr_explicit: 0.001            # AdamW (paper: SGD 0.001)
optimizer: adamw              # sgd = the paper; adamw: a from-scratch net learns nothing but the class prior with SGD in a CPU budget
momentum: 0.9
nesterov: false
weight_decay: 0.0001
milestones: [0.75, 0.9]
gammas: [0.5, 0.2]
ohem: 1.0                     # plain class-weighted mean; OHEM 0.25 from the first step underfits (docs/training.md)
ohem_count_ignored: false
implicit_weights: [1.0, 0.84, 0.68, 0.52, 0.36, 0.2]
implicit_offsets_per_step: 3  # offset 0 + 2 of the other 5 per sample and step (unbiased weights)
fv_loss_stride: 4             # FV loss at 176 x 48 (labels sampled at pixel centres)
fv_render: direct
flip: true
brightness: 0.2
contrast: 0.2
saturation: 0.2
train_image_wh: null          # the profile's 704 x 192
precision: auto               # bf16_3d on AMX / AVX512-BF16 CPUs (3-D convs in bf16, 2-D in fp32), bf16 on CUDA
channels_last: true
num_threads: 1                # per process; use both cores with torchrun --nproc_per_node 2 (robust on a busy box)
num_workers: 0
device: auto
seed: 0
log_every: 10
checkpoint_every: 200
keep_checkpoints: 3
time_limit_min: null
stop_at_step: 0
val_every: 250                # validation on --val extracts every 250 steps (0 = never): metrics.jsonl, best.pt, curve.png
val_frames: 40                # frames of the val extracts, spread evenly
val_labels: auto              # the labels the run trains on (a --labels pseudo run never selects on bev_gt)
early_stop_patience: 0        # validations without improvement before a clean stop (0 = off)
early_stop_min_delta: 0.0     # mIoU points
