# Fine-tuning stage 2 of the single-frame detector: stage 1's weights (single_frame_finetune1.yaml,
# run into out/sf_ft1), the same loss, 10,000 more steps of cosine from 5e-4.
# Run by results/single_frame/finetune.sh.
# Session 15 added inference.merge_iou: 0.5 (weighted box merging; inference only): held-out
# AP@0.5 / AP@0.7 70.0 / 25.3 -> 71.9 / 27.3, test-split mean 56.0 / 13.6 -> 58.2 / 14.8.
backbone:
  grid:
    range: [-51.2, -51.2, -3.0, 51.2, 51.2, 1.0]   # x/y/z min, x/y/z max (m), sensor frame
    voxel_size: [0.4, 0.4, 0.4]
  point_channels: 16
  enc_channels: 16
  blocks_per_stage: 1
  down_kernel: 2
  local_channels: 64
  global_channels: 16          # P~g is not read by the single-frame detector
  dilation_convs: 3
  leaky_slope: 0.1
head:
  hidden: 64
  layers: 2
  prior: 0.01
loss:
  targets: gaussian            # or footprint (0/1 inside the box: the first detector's, an ablation)
  heat: { alpha: 2.0, beta: 4.0 }
  cls_weight: 1.0
  reg_weight: 1.0
  beta: 0.111
  min_radius: 0.8
train:
  seed: 1
  steps: 10000
  batch_size: 1
  schedule:
    peak_lr: 0.0005
    warmup_steps: 100
    decay: { kind: cosine, min_ratio: 0.05 }
  optimizer: { beta1: 0.9, beta2: 0.98, eps: 1.0e-8, weight_decay: 0.01 }
  grad_clip: 35.0
  checkpoint_every: 500
  init_from: out/sf_ft1/checkpoints/step-005000/params.safetensors
data:
  source: generated
  train:
    - out/single_frame/s1/train/intersection
    - out/single_frame/s1/train/t-junction
    - out/single_frame/s1/train/roundabout
    - out/single_frame/s2/train/intersection
    - out/single_frame/s2/train/t-junction
    - out/single_frame/s2/train/roundabout
  val: [out/single_frame/s8/val/intersection]
  augment: true
  ego_motion: compensate
  train_agents: all
inference:
  score_threshold: 0.5
  iou_threshold: 0.1
  max_boxes: 500
  merge_iou: 0.5               # weighted box merging after NMS (session 15; results/streamlts/README.md)
