//! Test helper: analytic gradients of `sum(f(inputs) * r)` against central finite differences.

use candle_core::{Device, Result, Shape, Tensor, Var};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Random f64 inputs of `shapes`; every input must get a non-zero gradient that matches finite
/// differences at a sample of entries.
pub fn check_gradient<S: Into<Shape> + Clone>(
    shapes: &[S],
    f: impl Fn(&[Tensor]) -> Result<Tensor>,
    seed: u64,
) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let dev = Device::Cpu;
    let vars: Vec<Var> = shapes
        .iter()
        .map(|s| {
            let s: Shape = s.clone().into();
            let v: Vec<f64> = (0..s.elem_count()).map(|_| rng.random_range(-1.5..1.5)).collect();
            Var::from_vec(v, s, &dev).unwrap()
        })
        .collect();
    let inputs: Vec<Tensor> = vars.iter().map(|v| v.as_tensor().clone()).collect();
    let out = f(&inputs).unwrap();
    let r: Vec<f64> = (0..out.elem_count()).map(|_| rng.random_range(-1.0..1.0)).collect();
    let r = Tensor::from_vec(r, out.shape(), &dev).unwrap();
    let loss = |xs: &[Tensor]| -> f64 {
        (f(xs).unwrap() * &r).unwrap().sum_all().unwrap().to_scalar().unwrap()
    };
    let grads = (out * &r).unwrap().sum_all().unwrap().backward().unwrap();
    let eps = 1e-6;
    for (vi, var) in vars.iter().enumerate() {
        let g: Vec<f64> = grads
            .get(var.as_tensor())
            .expect("input has no gradient")
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap();
        assert!(g.iter().any(|v| v.abs() > 1e-12), "input {vi} has an all-zero gradient");
        let base: Vec<f64> = var.as_tensor().flatten_all().unwrap().to_vec1().unwrap();
        for _ in 0..8 {
            let i = rng.random_range(0..base.len());
            let at = |e: f64| {
                let mut v = base.clone();
                v[i] += e;
                let mut xs = inputs.clone();
                xs[vi] = Tensor::from_vec(v, var.shape(), &dev).unwrap();
                loss(&xs)
            };
            let fd = (at(eps) - at(-eps)) / (2.0 * eps);
            let tol = 1e-5 * (1.0 + fd.abs());
            assert!(
                (fd - g[i]).abs() < tol,
                "input {vi}[{i}]: finite difference {fd} vs analytic {}",
                g[i]
            );
        }
    }
}
