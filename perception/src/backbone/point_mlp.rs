//! The point MLP (streamlts.md step 2): per point `Linear -> norm -> ReLU` on the 7 input
//! features, then the mean over the points of each voxel.

use super::config::Config;
use crate::nn::{linear_no_bias, BatchNorm, Linear};
use crate::sparse::scatter_mean::scatter_mean;
use crate::sparse::voxelize::{Voxelized, POINT_FEATURES};
use crate::sparse::SparseTensor;
use candle_core::{Device, Result, Tensor};
use candle_nn::{Module, VarBuilder};

#[derive(Debug, Clone)]
pub struct PointMlp {
    linear: Linear,
    norm: BatchNorm,
}

impl PointMlp {
    pub fn new(vb: VarBuilder, cfg: &Config) -> Result<Self> {
        Ok(Self {
            linear: linear_no_bias(POINT_FEATURES, cfg.point_channels, vb.pp("linear"))?,
            norm: BatchNorm::new(vb.pp("norm"), cfg.point_channels)?,
        })
    }

    /// Stride-1 voxel features `[V, point_channels]`.
    pub fn forward(
        &self,
        voxels: &Voxelized,
        device: &Device,
        train: bool,
    ) -> Result<SparseTensor> {
        let p = Tensor::from_slice(
            &voxels.point_features,
            (voxels.num_points(), POINT_FEATURES),
            device,
        )?;
        let h = self.norm.forward(&self.linear.forward(&p)?, train)?.relu()?;
        let v = scatter_mean(&h, voxels.assignment.clone())?;
        Ok(SparseTensor::new(v, voxels.key(), voxels.cache.clone())?)
    }
}
