//! Smooth L1 (Huber with slope 1) regression loss over the valid rows of a code matrix.

use candle_core::{Result, Tensor};

/// Per-element smooth L1 with threshold `beta`: `0.5 d^2 / beta` below it, `d - 0.5 beta` above.
pub fn smooth_l1(pred: &Tensor, target: &Tensor, beta: f64) -> Result<Tensor> {
    let d = (pred - target)?.abs()?;
    let quad = (d.sqr()? * (0.5 / beta))?;
    let lin = (&d - 0.5 * beta)?;
    d.lt(beta)?.where_cond(&quad, &lin)
}

/// Smooth L1 of `pred` against `target` (both `[N, D]`) over the rows where `valid` (`[N]`, 0/1)
/// is set: the sum over the D columns, averaged over valid rows (0 when none is valid).
pub fn masked_smooth_l1(
    pred: &Tensor,
    target: &Tensor,
    valid: &Tensor,
    beta: f64,
) -> Result<Tensor> {
    let w = valid.to_dtype(pred.dtype())?.unsqueeze(1)?;
    let n = w.sum_all()?.to_scalar::<f32>()?.max(1.0);
    smooth_l1(pred, target, beta)?.broadcast_mul(&w)?.sum_all()? / n as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    #[test]
    fn quadratic_inside_linear_outside() {
        let p = Tensor::new(&[0.5f32, -3.0, 1.0], &Device::Cpu).unwrap();
        let t = Tensor::new(&[0f32, 0.0, 1.0], &Device::Cpu).unwrap();
        let l = smooth_l1(&p, &t, 1.0).unwrap().to_vec1::<f32>().unwrap();
        assert_eq!(l, vec![0.125, 2.5, 0.0]);
    }

    #[test]
    fn invalid_rows_do_not_count() {
        let p = Tensor::new(&[[1f32, 1.0], [100.0, 100.0]], &Device::Cpu).unwrap();
        let t = Tensor::zeros((2, 2), candle_core::DType::F32, &Device::Cpu).unwrap();
        let v = Tensor::new(&[1f32, 0.0], &Device::Cpu).unwrap();
        let l = masked_smooth_l1(&p, &t, &v, 1.0).unwrap().to_scalar::<f32>().unwrap();
        assert_eq!(l, 1.0);
    }
}
