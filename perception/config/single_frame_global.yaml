# The single-frame detector with a head on P~g (`global_head:`, the paper's RoI head on the global
# map): the shipped weights (perception/weights/single_frame_cpu.safetensors) fine-tuned 2,000
# steps with that head's loss added at a tenth of the RoI head's weight (cosine from 2e-4; the
# new head starts from its seeded initialisation, `train.init_new`). It trains the `to_global`
# conv that no earlier run trained, and gives StreamLTS a score that trains to rank its global
# tokens by. Session 13: held-out 81.4 / 58.5 / 21.2 (AP@0.3 / 0.5 / 0.7) against the shipped
# weights' 88.5 / 70.0 / 25.3: restarting the schedule cost recall (results/streamlts/stage4g).
# Run by results/streamlts/global_head.sh (then streamlts_cpu_stage4g.yaml).
backbone:
  grid:
    range: [-51.2, -51.2, -3.0, 51.2, 51.2, 1.0]   # x/y/z min, x/y/z max (m), sensor frame
    voxel_size: [0.4, 0.4, 0.4]
  point_channels: 16
  enc_channels: 16
  blocks_per_stage: 1
  down_kernel: 2
  local_channels: 64
  global_channels: 16          # P~g: read by the global head (trained) and StreamLTS's tokens
  dilation_convs: 3
  leaky_slope: 0.1
head:
  hidden: 64
  layers: 2
  prior: 0.01
global_head:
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
  global_weight: 0.1           # the global head's losses move the trained backbone a tenth as much
train:
  seed: 1
  steps: 2000
  batch_size: 1
  schedule:
    peak_lr: 0.0002
    warmup_steps: 100
    decay: { kind: cosine, min_ratio: 0.05 }
  optimizer: { beta1: 0.9, beta2: 0.98, eps: 1.0e-8, weight_decay: 0.01 }
  grad_clip: 35.0
  checkpoint_every: 500
  init_from: perception/weights/single_frame_cpu.safetensors
  init_new: [global_head]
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
