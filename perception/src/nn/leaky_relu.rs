//! LeakyReLU as one op (candle-nn's is five ops, each a pass over the tensor).

use crate::nn::cpu::slice;
use candle_core::{CpuStorage, CustomOp1, CustomOp2, Layout, Result, Shape, Tensor, WithDType};

/// The op's name in errors.
const OP: &str = "leaky-relu";

/// `x` where positive, `slope * x` elsewhere.
pub fn leaky_relu(x: &Tensor, slope: f64) -> Result<Tensor> {
    x.contiguous()?.apply_op1(LeakyRelu(slope))
}

struct LeakyRelu(f64);
struct LeakyReluGrad(f64);

fn fwd<T: WithDType>(x: &[T], slope: f64) -> Vec<T> {
    let s = T::from_f64(slope);
    x.iter().map(|&v| if v > T::zero() { v } else { v * s }).collect()
}

fn grad<T: WithDType>(x: &[T], g: &[T], slope: f64) -> Vec<T> {
    let s = T::from_f64(slope);
    x.iter().zip(g).map(|(&v, &g)| if v > T::zero() { g } else { g * s }).collect()
}

impl CustomOp1 for LeakyRelu {
    fn name(&self) -> &'static str {
        "leaky-relu"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let out = match s {
            CpuStorage::F32(_) => CpuStorage::F32(fwd(slice::<f32>(OP, s, l)?, self.0)),
            CpuStorage::F64(_) => CpuStorage::F64(fwd(slice::<f64>(OP, s, l)?, self.0)),
            _ => candle_core::bail!(
                "leaky-relu supports f32 and f64, got {:?}",
                candle_core::backend::BackendStorage::dtype(s)
            ),
        };
        Ok((out, l.shape().clone()))
    }

    fn bwd(&self, arg: &Tensor, _res: &Tensor, g: &Tensor) -> Result<Option<Tensor>> {
        Ok(Some(arg.apply_op2_no_bwd(&g.contiguous()?, &LeakyReluGrad(self.0))?))
    }
}

impl CustomOp2 for LeakyReluGrad {
    fn name(&self) -> &'static str {
        "leaky-relu-grad"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let out = match (s1, s2) {
            (CpuStorage::F32(_), CpuStorage::F32(_)) => {
                CpuStorage::F32(grad(slice::<f32>(OP, s1, l1)?, slice(OP, s2, l2)?, self.0))
            }
            (CpuStorage::F64(_), CpuStorage::F64(_)) => {
                CpuStorage::F64(grad(slice::<f64>(OP, s1, l1)?, slice(OP, s2, l2)?, self.0))
            }
            _ => candle_core::bail!("leaky-relu backward supports f32 and f64"),
        };
        Ok((out, l1.shape().clone()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::gradcheck::check_gradient;
    use candle_core::Device;

    #[test]
    fn values_and_gradient() {
        let x = Tensor::new(&[-2.0f64, -0.5, 0.5, 3.0], &Device::Cpu).unwrap();
        let y: Vec<f64> = leaky_relu(&x, 0.1).unwrap().to_vec1().unwrap();
        assert_eq!(y, vec![-0.2, -0.05, 0.5, 3.0]);
        check_gradient(&[(4, 3)], |v| leaky_relu(&v[0], 0.1), 1);
    }
}
