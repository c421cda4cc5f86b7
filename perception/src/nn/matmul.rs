//! The one raw GEMM call of the fused ops (sparse conv, attention): `gemm` crate, single-threaded
//! (the ops parallelise over their own blocks).

use candle_core::WithDType;

/// Row-major `c (m x n) = [c +] scale * a (m x k) b (k x n)`, `a` and `b` given by
/// `(row stride, column stride)` so transposes are free.
#[allow(clippy::too_many_arguments)]
pub(crate) fn gemm<T: WithDType>(
    m: usize,
    n: usize,
    k: usize,
    c: &mut [T],
    a: &[T],
    a_strides: (isize, isize),
    b: &[T],
    b_strides: (isize, isize),
    accumulate: bool,
    scale: T,
) {
    if m == 0 || n == 0 {
        return;
    }
    let reach = |(rs, cs): (isize, isize), rows: usize, cols: usize| {
        (rows as isize - 1) * rs + (cols as isize - 1) * cs
    };
    assert!(
        c.len() >= m * n
            && (k == 0
                || (reach(a_strides, m, k) < a.len() as isize
                    && reach(b_strides, k, n) < b.len() as isize))
    );
    // SAFETY: the assert above keeps every element the strides reach inside the slices (all
    // strides are non-negative), and c is m x n row-major.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            c.as_mut_ptr(),
            1,
            n as isize,
            accumulate,
            a.as_ptr(),
            a_strides.1,
            a_strides.0,
            b.as_ptr(),
            b_strides.1,
            b_strides.0,
            T::one(),
            scale,
            false,
            false,
            false,
            gemm::Parallelism::None,
        )
    }
}

/// `[rows, cols]` row-major -> `[cols, rows]` row-major (gemm runs at half speed on a
/// column-major right-hand side, so the fused ops transpose small operands once instead).
pub(crate) fn transpose<T: WithDType>(a: &[T], rows: usize, cols: usize) -> Vec<T> {
    let mut t = vec![T::zero(); a.len()];
    for (r, row) in a.chunks_exact(cols).enumerate() {
        for (c, &v) in row.iter().enumerate() {
            t[c * rows + r] = v;
        }
    }
    t
}
