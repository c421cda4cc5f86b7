# The first trainable detector (single agent, single frame) on generated LiDAR frames,
# sized to train on 2 CPU cores; the frames come from results/first_detector_generated/run.sh.
backbone:
  grid:
    range: [-32.0, -32.0, -3.0, 32.0, 32.0, 1.0]   # x/y/z min, x/y/z max (m), sensor frame
    voxel_size: [0.4, 0.4, 0.4]
  point_channels: 16
  enc_channels: 16
  blocks_per_stage: 1
  down_kernel: 2
  local_channels: 32
  global_channels: 16          # P~g is not read by this single-frame detector
  dilation_convs: 3
  leaky_slope: 0.1
head:
  hidden: 32
  prior: 0.01                  # initial positive probability (sets the cls bias)
loss:
  focal: { gamma: 2.0, alpha: 0.25 }
  cls_weight: 2.0
  reg_weight: 1.0
  beta: 1.0
  min_radius: 0.8
train:
  seed: 1
  steps: 800
  batch_size: 1
  schedule:
    peak_lr: 0.002
    warmup_steps: 50
    decay: { kind: cosine, min_ratio: 0.05 }   # or { kind: step, milestones: [..], gamma: 0.1 }
  optimizer: { beta1: 0.9, beta2: 0.98, eps: 1.0e-8, weight_decay: 0.01 }
  grad_clip: 35.0
  checkpoint_every: 100
data:
  source: generated
  train: [out/first_detector/train/intersection, out/first_detector/train/t-junction, out/first_detector/train/roundabout]
  val: [out/first_detector/val/intersection]
  augment: true
  ego_motion: compensate      # or none: points as fired, labels in the sensor frame (ablation)
inference:
  score_threshold: 0.5
  iou_threshold: 0.1
  max_boxes: 500
