//! Layers with a backward pass. candle-nn's fused `LayerNorm`, `RmsNorm`, `softmax_last_dim` and
//! `sdpa` have none and silently cut the graph, so the model uses these instead.
//!
//! - `batch_norm`: batch norm over rows (`[N, C]`) with running statistics.
//! - `layer_norm`: layer norm over the last dim, with or without affine parameters.
//! - `linear`: fully connected layer as one op (candle-nn's backward is ten times slower).
//! - `leaky_relu`, `softmax`: fused element/row ops with hand-written backward.
//! - `scaled_dot_product`: fused blockwise attention with a recomputing backward; `attention`:
//!   multi-head attention with projections on top of it.
//! - `matmul`, `fast_exp`, `cpu`: the raw GEMM, the vectorised exp and the tensor-to-slice
//!   access the fused ops share.
//! - `seeded`: reproducible random tensors for tests and benchmarks.

pub mod attention;
pub mod batch_norm;
pub(crate) mod cpu;
pub(crate) mod fast_exp;
pub mod layer_norm;
pub mod leaky_relu;
pub mod linear;
pub(crate) mod matmul;
pub mod scaled_dot_product;
pub mod seeded;
pub mod softmax;

pub use attention::MultiHeadAttention;
pub use batch_norm::BatchNorm;
pub use layer_norm::{layer_norm, LayerNorm};
pub use leaky_relu::leaky_relu;
pub use linear::{linear, linear_no_bias, Linear};
pub use scaled_dot_product::scaled_dot_product_attention;
pub use softmax::softmax_last_dim;

#[cfg(test)]
pub(crate) mod gradcheck;
