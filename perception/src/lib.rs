//! `perception`: from frames to scored detections. Modules in data-flow order below: the
//! engine (`sparse`, `nn`, `backbone`), the model parts (`heads`, `detector`), `train`, then
//! `oracle`, `frame_detector` (the per-frame interface the `tacood` loop drives) and `eval`.

/// The 3-D backbone: point MLP, MinkUnet-like encoder with height compression (or a Table 1
/// baseline's pillar / VoxelNet encoder, `backbone.kind`), DilationConv.
pub mod backbone;
/// Oriented-box geometry: the one rotated BEV IoU and the rotated BEV NMS.
pub mod boxes;
/// The first trainable detector (single frame): backbone + center head, training, held-out AP.
pub mod detector;
/// Scoring: ground truth and detections files, matching, AP, metrics.json, PR plot.
pub mod eval;
/// `FrameDetector`: one frame in, boxes at `t_aligned` out, the model's memory carried along.
pub mod frame_detector;
/// Detection heads: box coding, targets, focal / smooth-L1 losses, the center head.
pub mod heads;
/// Layers with backward that candle-nn lacks or runs slowly: batch/layer norm, LeakyReLU, softmax,
/// attention, linear, seeded init.
pub mod nn;
/// Reference detectors without learning (oracle-aligned, -observed, -extrapolated).
pub mod oracle;
/// Sparse tensors, kernel maps and the fused sparse convolution (with backward) on candle.
pub mod sparse;
/// StreamLTS: per-query timestamps, the memory queue, TempFusion (MTA, hybrid decoder, LQDet),
/// SpatialFusion (GQDet), the `StreamLts` model, and the synthetic time experiment.
pub mod streamlts;
/// Training machinery: parameters, AdamW, schedules, checkpoints, logs, synthetic scenes.
pub mod train;
