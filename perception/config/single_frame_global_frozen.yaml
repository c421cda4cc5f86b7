# The clean version of single_frame_global.yaml: the shipped single-frame detector
# (perception/weights/single_frame_cpu.safetensors) with a head on P~g trained 2,000 steps while
# everything else stays frozen (`train.trainable`: only the new head and the to_global conv
# train; every other variable, the batch norms' running statistics included, is kept bit for
# bit), so its P^l and RoI head are the shipped ones and only P~g and the token score are new.
# Session 13's fine-tune of the whole detector with that head cost the local detector recall
# (AP@0.5 70.0 -> 58.5), which hid what trained global tokens are worth. Cosine from 1e-3: what
# trains is new. Run by results/streamlts/global_head.sh frozen (then streamlts_cpu_stage4gf.yaml).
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
  global_weight: 1.0           # (only the global head and to_global train: the weight changes nothing)
train:
  seed: 1
  steps: 2000
  batch_size: 1
  schedule:
    peak_lr: 0.001
    warmup_steps: 100
    decay: { kind: cosine, min_ratio: 0.05 }
  optimizer: { beta1: 0.9, beta2: 0.98, eps: 1.0e-8, weight_decay: 0.01 }
  grad_clip: 35.0
  checkpoint_every: 500
  init_from: perception/weights/single_frame_cpu.safetensors
  init_new: [global_head]
  trainable: [global_head., backbone.minkunet.to_global.]   # all else frozen, statistics included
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
