# StreamLTS at the paper's sizes (GPU scale): the same code as streamlts_cpu.yaml, other
# numbers. Backbone as perception/config/paper.yaml; TempFusion: d_model 256, 8 heads,
# K_roi 1024, K_g 512, K_q 256, T 4.
backbone:
  grid:
    range: [-140.8, -38.4, -3.0, 140.8, 38.4, 1.0]  # x/y/z min, x/y/z max (m), ego sensor frame
    voxel_size: [0.4, 0.4, 0.4]
  point_channels: 32
  enc_channels: 64
  blocks_per_stage: 2
  down_kernel: 2
  local_channels: 256
  global_channels: 256
  dilation_convs: 3
  leaky_slope: 0.1
head:
  hidden: 256
  layers: 2
  prior: 0.01
streamlts:
  temp_fusion:
    d_model: 256
    heads: 8
    ffn: 1024
    k_roi: 1024
    k_g: 512
    k_q: 256
    frames: 4
    motion_freqs: 4
    position_period: 4.0
    qdet: { hidden: 256, layers: 2, prior: 0.01 }
  ablations:
    time: point_wise
    current_query_time: true
    temp_fusion: true
    global_attention: true
    roi_regression: true
    dilation_conv: true
    relative_motion: true
  detach_memory: true
  union_cell: 0.8
inference:
  score_threshold: 0.5
  iou_threshold: 0.1
  max_boxes: 500
