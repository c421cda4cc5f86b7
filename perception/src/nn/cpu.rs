//! The CPU slices behind candle tensors, for the fused ops' kernels (one place for the
//! contiguity and device checks every op needs).

use candle_core::{CpuStorage, Layout, Result, Storage, Tensor, WithDType};

/// The elements of a contiguous CPU storage as `T`; `op` names the op in the error.
pub(crate) fn slice<'a, T: WithDType>(op: &str, s: &'a CpuStorage, l: &Layout) -> Result<&'a [T]> {
    let (a, b) = l
        .contiguous_offsets()
        .ok_or_else(|| candle_core::Error::msg(format!("{op} needs contiguous inputs")))?;
    Ok(&s.as_slice::<T>()?[a..b])
}

/// Runs `f` on the contiguous CPU slices of `ts` (the backward passes, which get tensors).
pub(crate) fn with_slices<T: WithDType, R, const N: usize>(
    op: &str,
    ts: [&Tensor; N],
    f: impl FnOnce([&[T]; N]) -> R,
) -> Result<R> {
    let guards = ts.map(|t| t.storage_and_layout());
    let mut slices = Vec::with_capacity(N);
    for (s, l) in &guards {
        match &**s {
            Storage::Cpu(s) => slices.push(slice(op, s, l)?),
            _ => candle_core::bail!("{op} runs on the CPU only"),
        }
    }
    let slices: [&[T]; N] =
        slices.try_into().unwrap_or_else(|_| unreachable!("one slice per tensor"));
    Ok(f(slices))
}
