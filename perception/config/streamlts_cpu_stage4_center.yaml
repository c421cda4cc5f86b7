# StreamLTS stage 4 fine-tuned as streamlts_cpu_stage4_lowlr.yaml, with the centre's regression
# weighed 4 times (loss.group_weights.center). Why: replacing the held-out boxes' centre errors
# by zero raised AP@0.7 from 59.2 to 87.8 (longitudinal alone 78.0, lateral alone 80.4), while
# exact sizes or headings moved it by less than 2 (session 14's analysis,
# results/streamlts/README.md): AP@0.7 rests on the centre. Run by
# results/streamlts/train.sh stage4c (session 14).
backbone:
  grid:
    range: [-51.2, -51.2, -3.0, 51.2, 51.2, 1.0]   # x/y/z min, x/y/z max (m), sensor frame
    voxel_size: [0.4, 0.4, 0.4]
  point_channels: 16
  enc_channels: 16
  blocks_per_stage: 1
  down_kernel: 2
  local_channels: 64
  global_channels: 16          # P~g: the global tokens (its to_global conv is untrained in the single-frame weights)
  dilation_convs: 3
  leaky_slope: 0.1
head:
  hidden: 64
  layers: 2
  prior: 0.01
streamlts:
  temp_fusion:
    d_model: 64
    heads: 4
    ffn: 128
    k_roi: 256        # current queries per agent and frame
    k_g: 128          # global tokens (top cells of P~g by feature norm)
    k_q: 64           # queries pushed into the memory per frame
    frames: 3         # memory frames T
    motion_freqs: 4   # NeRF frequencies of [vx, vy, age, E(3x4)]
    position_period: 4.0   # shortest period of the sine position embedding, m
    qdet: { hidden: 64, layers: 2, prior: 0.01 }   # LQDet and GQDet
  ablations:
    time: point_wise           # frame_wise: the "no point time" ablation
    current_query_time: true   # current queries get their own tau (the reference code: frame time)
    temp_fusion: true          # false: LQDet on the RoI features, no memory
    global_attention: true     # false: no cross-attention to the global tokens
    roi_regression: true       # false: queries at their cell centres
    dilation_conv: true        # false: the backbone without DilationConv
    relative_motion: true      # false: TempFusion without its relative-motion attention (ours)
  detach_memory: true
  union_cell: 0.8
  spatial_keys: masked
inference:
  score_threshold: 0.5
  iou_threshold: 0.1
  max_boxes: 500
# Sequence training (`tacood train --config perception/config/streamlts_cpu.yaml`): the
# single-frame detector's backbone and RoI head frozen, TempFusion and SpatialFusion trained
# on 4-frame windows of the generated scenarios (results/streamlts/README.md).
loss:
  targets: gaussian
  heat: { alpha: 2.0, beta: 4.0 }
  cls_weight: 1.0
  reg_weight: 1.0
  beta: 0.111
  min_radius: 0.8
  group_weights: { center: 4.0 }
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
  checkpoint_every: 250
  init_from: perception/weights/streamlts_cpu_stage4.safetensors
sequence:
  single_frame_weights: perception/weights/single_frame_cpu.safetensors
  window: 4
  latency_frames: [0, 1, 2]        # cooperators from t, t-1 or t-2 (0 / 100 / 200 ms)
  eval_latency_frames: [0, 1, 2]
  train:
    - out/single_frame/s1/train/intersection
    - out/single_frame/s1/train/t-junction
    - out/single_frame/s1/train/roundabout
    - out/single_frame/s2/train/intersection
    - out/single_frame/s2/train/t-junction
    - out/single_frame/s2/train/roundabout
  val: [out/single_frame/s8/val/intersection]
