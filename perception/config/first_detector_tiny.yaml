# A seconds-long run of the first detector (CI smoke test): small grid, few channels, few scenes.
backbone:
  grid:
    range: [-12.8, -12.8, -3.0, 12.8, 12.8, 1.0]
    voxel_size: [0.4, 0.4, 0.4]
  point_channels: 8
  enc_channels: 8
  blocks_per_stage: 1
  down_kernel: 2
  local_channels: 16
  global_channels: 8
  dilation_convs: 1
  leaky_slope: 0.1
head:
  hidden: 16
train:
  seed: 3
  steps: 12
  batch_size: 1
  schedule:
    peak_lr: 0.005
    warmup_steps: 2
    decay: { kind: cosine, min_ratio: 0.1 }   # or { kind: step, milestones: [..], gamma: 0.1 }
  checkpoint_every: 5
data:
  source: synthetic
  scenes:
    seed: 5
    train_scenes: 4
    val_scenes: 2
    area: [-12.0, -12.0, 12.0, 12.0]
    boxes: [2, 4]
    ground_points: 1500
  augment: false
