//! Kernel maps: for each kernel offset, the (input row, output row) pairs it connects. One file
//! per conv kind builds its map (and its output coordinate set where that differs).

mod buckets;
mod dilate;
mod downsample;
pub mod height;
mod submanifold;

pub use buckets::Buckets;
pub use dilate::dilate_2d;
pub use downsample::downsample;
pub use height::height_compress;
pub use submanifold::submanifold;

use std::sync::{Arc, OnceLock};

/// Which map to build from an input coordinate set (the other half of the cache key).
#[derive(Clone, Copy, Debug, Hash, PartialEq, Eq)]
pub enum MapKind {
    /// Output set = input set; offsets `{-k/2..=k/2}^dim`.
    Submanifold { kernel: u8 },
    /// Stride-2 down-sampling to `floor(c / 2)`; offsets `{0,1}^dim` (kernel 2) or `{-1,0,1}^dim`
    /// (kernel 3) around `2 o`.
    Down { kernel: u8 },
    /// The transpose of `Down` (from the coarse set back to this fine set).
    Up { kernel: u8 },
    /// 2-D: output set = input grown by `kernel/2` cells in x and y.
    Dilate { kernel: u8 },
    /// 3-D -> BEV: offset index = z level (`levels` of them), output `(b, x, y)`.
    HeightCompress { levels: u8 },
}

/// Pairs grouped by kernel offset (CSR): offset `k` owns `in_idx[start[k]..start[k+1]]`.
#[derive(Debug, Clone)]
pub struct KernelMap {
    pub n_in: usize,
    pub n_out: usize,
    start: Vec<usize>,
    in_idx: Vec<u32>,
    out_idx: Vec<u32>,
    /// Offsets that connect row `i` to row `i` for every row (the centre of a submanifold
    /// kernel): the conv skips their gather and scatter.
    identity: Vec<bool>,
    /// The pairs bucketed by output block (forward pass) and by input block (backward), built
    /// on first use and kept with the map.
    by_out: OnceLock<Arc<Buckets>>,
    by_in: OnceLock<Arc<Buckets>>,
}

impl PartialEq for KernelMap {
    fn eq(&self, o: &Self) -> bool {
        (self.n_in, self.n_out, &self.start, &self.in_idx, &self.out_idx, &self.identity)
            == (o.n_in, o.n_out, &o.start, &o.in_idx, &o.out_idx, &o.identity)
    }
}

impl KernelMap {
    /// From per-offset `(input rows, output rows)` lists.
    pub fn from_offsets(n_in: usize, n_out: usize, per_offset: Vec<(Vec<u32>, Vec<u32>)>) -> Self {
        let total = per_offset.iter().map(|(i, _)| i.len()).sum();
        let mut start = Vec::with_capacity(per_offset.len() + 1);
        let mut in_idx = Vec::with_capacity(total);
        let mut out_idx = Vec::with_capacity(total);
        let mut identity = Vec::with_capacity(per_offset.len());
        start.push(0);
        for (i, o) in per_offset {
            let is_id = |v: &[u32]| v.iter().enumerate().all(|(r, &x)| x as usize == r);
            identity.push(n_in == n_out && i.len() == n_in && is_id(&i) && is_id(&o));
            assert_eq!(i.len(), o.len(), "kernel map offset with unequal pair lists");
            debug_assert!(
                i.iter().all(|&r| (r as usize) < n_in) && o.iter().all(|&r| (r as usize) < n_out)
            );
            in_idx.extend_from_slice(&i);
            out_idx.extend_from_slice(&o);
            start.push(in_idx.len());
        }
        Self {
            n_in,
            n_out,
            start,
            in_idx,
            out_idx,
            identity,
            by_out: OnceLock::new(),
            by_in: OnceLock::new(),
        }
    }

    /// Pairs bucketed by output row block (for passes that own output rows).
    pub fn by_output(&self) -> &Buckets {
        self.by_out.get_or_init(|| {
            Arc::new(Buckets::build(self.n_out, self.volume(), |k| {
                let (i, o) = self.pairs(k);
                (o, i)
            }))
        })
    }

    /// Pairs bucketed by input row block (for passes that own input rows).
    pub fn by_input(&self) -> &Buckets {
        self.by_in
            .get_or_init(|| Arc::new(Buckets::build(self.n_in, self.volume(), |k| self.pairs(k))))
    }

    /// Kernel volume (number of offsets).
    pub fn volume(&self) -> usize {
        self.start.len() - 1
    }

    /// Total number of pairs over all offsets.
    pub fn num_pairs(&self) -> usize {
        self.in_idx.len()
    }

    /// `(input rows, output rows)` of offset `k`.
    pub fn pairs(&self, k: usize) -> (&[u32], &[u32]) {
        let r = self.start[k]..self.start[k + 1];
        (&self.in_idx[r.clone()], &self.out_idx[r])
    }

    /// Whether offset `k` maps every row onto itself.
    pub fn is_identity(&self, k: usize) -> bool {
        self.identity[k]
    }

    /// The same connections read backwards (input and output swapped): a transposed conv.
    pub fn transposed(&self) -> Self {
        Self {
            n_in: self.n_out,
            n_out: self.n_in,
            start: self.start.clone(),
            in_idx: self.out_idx.clone(),
            out_idx: self.in_idx.clone(),
            identity: self.identity.clone(),
            by_out: self.by_in.clone(),
            by_in: self.by_out.clone(),
        }
    }
}

/// Offsets of a cubic (or square, `dim` 2, z = 0) kernel with components in `lo..=hi`, x outermost.
pub(crate) fn cube_offsets(dim: usize, lo: i32, hi: i32) -> Vec<[i32; 3]> {
    let zs: Vec<i32> = if dim == 3 { (lo..=hi).collect() } else { vec![0] };
    let mut out = Vec::new();
    for x in lo..=hi {
        for y in lo..=hi {
            for &z in &zs {
                out.push([x, y, z]);
            }
        }
    }
    out
}
