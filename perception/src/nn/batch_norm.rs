//! Batch norm over the rows of `[N, C]` (every voxel or cell is a sample), composed from ops with
//! backward; running statistics are variables without gradient, so they are saved with the model
//! and left alone by the optimiser.

use candle_core::{Result, Tensor, Var};
use candle_nn::{Init, VarBuilder};

#[derive(Debug, Clone)]
pub struct BatchNorm {
    weight: Tensor,
    bias: Tensor,
    running_mean: Var,
    running_var: Var,
    momentum: f64,
    eps: f64,
}

impl BatchNorm {
    /// Parameters `weight` (1), `bias` (0); statistics `running_mean` (0), `running_var` (1).
    pub fn new(vb: VarBuilder, channels: usize) -> Result<Self> {
        Ok(Self {
            weight: vb.get_with_hints(channels, "weight", Init::Const(1.0))?,
            bias: vb.get_with_hints(channels, "bias", Init::Const(0.0))?,
            running_mean: Var::from_tensor(&vb.get_with_hints(channels, "running_mean", Init::Const(0.0))?)?,
            running_var: Var::from_tensor(&vb.get_with_hints(channels, "running_var", Init::Const(1.0))?)?,
            momentum: 0.1,
            eps: 1e-5,
        })
    }

    /// Training: batch statistics (and an update of the running ones); evaluation: running ones.
    pub fn forward(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        let n = x.dim(0)?;
        let xn = if train && n > 1 {
            let mean = x.mean_keepdim(0)?;
            let xc = x.broadcast_sub(&mean)?;
            let var = xc.sqr()?.mean_keepdim(0)?;
            let m = self.momentum;
            let unbiased = (var.detach().squeeze(0)? * (n as f64 / (n as f64 - 1.0)))?;
            self.running_mean.set(&((self.running_mean.as_tensor() * (1.0 - m))? + (mean.detach().squeeze(0)? * m)?)?)?;
            self.running_var.set(&((self.running_var.as_tensor() * (1.0 - m))? + (unbiased * m)?)?)?;
            xc.broadcast_div(&(var + self.eps)?.sqrt()?)?
        } else {
            let sd = (self.running_var.as_tensor() + self.eps)?.sqrt()?;
            x.broadcast_sub(self.running_mean.as_tensor())?.broadcast_div(&sd)?
        };
        xn.broadcast_mul(&self.weight)?.broadcast_add(&self.bias)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::gradcheck::check_gradient;
    use candle_core::{DType, Device, Tensor};
    use candle_nn::VarMap;

    #[test]
    fn gradient_matches_finite_differences() {
        let vm = VarMap::new();
        let bn = BatchNorm::new(VarBuilder::from_varmap(&vm, DType::F64, &Device::Cpu), 3).unwrap();
        check_gradient(&[(7, 3)], |v| bn.forward(&v[0], true), 4);
    }

    #[test]
    fn train_normalises_and_updates_running_stats() {
        let vm = VarMap::new();
        let bn = BatchNorm::new(VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu), 4).unwrap();
        let x = Tensor::randn(0f32, 1.0, (500, 4), &Device::Cpu).unwrap().affine(3.0, 5.0).unwrap();
        let y = bn.forward(&x, true).unwrap();
        let m: Vec<f32> = y.mean(0).unwrap().to_vec1().unwrap();
        assert!(m.iter().all(|m| m.abs() < 1e-4));
        let rm: Vec<f32> = bn.running_mean.as_tensor().to_vec1().unwrap();
        assert!(rm.iter().all(|v| (v - 0.5).abs() < 0.1), "running mean moved by momentum 0.1 towards 5: {rm:?}");
        // Evaluation uses the running statistics, so it does not centre the batch.
        let e: Vec<f32> = bn.forward(&x, false).unwrap().mean(0).unwrap().to_vec1().unwrap();
        assert!(e.iter().all(|v| *v > 1.0));
        // The training graph reaches weight and bias, and not the running statistics.
        let g = y.sqr().unwrap().sum_all().unwrap().backward().unwrap();
        assert!(g.get(&bn.weight).is_some() && g.get(&bn.bias).is_some());
        assert!(g.get(bn.running_mean.as_tensor()).is_none());
    }
}
