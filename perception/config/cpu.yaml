# StreamLTS sizes that train on 2 CPU cores. Each module reads its own section.
backbone:
  grid:
    range: [-48.0, -48.0, -3.0, 48.0, 48.0, 1.0]   # x/y/z min, x/y/z max (m), ego sensor frame
    voxel_size: [0.4, 0.4, 0.4]
  point_channels: 16
  enc_channels: 16
  blocks_per_stage: 1
  down_kernel: 2
  local_channels: 64
  global_channels: 64
  dilation_convs: 3
  leaky_slope: 0.1
