# The single-frame detector (StreamLTS's local RoI/LQDet stage, streamlts.md) sized to train on
# 2 CPU cores: voxels, MinkUnet-like encoder, stride-2 BEV P^l, DilationConv, a centre head with
# separate classification and regression trunks, centre-peaked targets. Trained on every agent's
# revolutions (CAVs and the RSU, each in its own sensor frame) of the three shipped scenarios
# with two seeds; held out: the intersection with seed 8 (the ego's frames).
# Frames: results/single_frame/run.sh. The shipped weights: perception/weights/.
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
  beta: 1.0
  min_radius: 0.8
train:
  seed: 1
  steps: 4000
  batch_size: 1
  schedule:
    peak_lr: 0.002
    warmup_steps: 200
    decay: { kind: cosine, min_ratio: 0.05 }
  optimizer: { beta1: 0.9, beta2: 0.98, eps: 1.0e-8, weight_decay: 0.01 }
  grad_clip: 35.0
  checkpoint_every: 500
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
