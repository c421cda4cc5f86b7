# StreamLTS sizes of the paper (GPU scale). Each module reads its own section.
backbone:
  kind: minkunet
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
