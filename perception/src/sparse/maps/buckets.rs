//! A kernel map's pairs regrouped by row block of one side (output rows for the forward pass,
//! input rows for the backward): bucket (block, offset) is one contiguous range, so one task owns
//! a block's rows outright and sums into them in offset order. No per-thread copy of the output,
//! no reduction, and the result does not depend on the thread count.

/// Pairs bucketed by `(row block of the blocked side, offset)`, CSR over buckets.
#[derive(Debug)]
pub struct Buckets {
    /// Rows per block (a multiple of 64; the last block may be shorter).
    pub block: usize,
    /// Rows of the blocked side.
    pub n_rows: usize,
    volume: usize,
    start: Vec<usize>,
    rows: Vec<u32>,
    others: Vec<u32>,
}

impl Buckets {
    /// Block size for `n_rows` rows: about 24 blocks, 256 to 2048 rows each. Depends on the map
    /// only, never on the thread count.
    pub fn block_size(n_rows: usize) -> usize {
        (n_rows / 24).clamp(256, 2048).div_ceil(64) * 64
    }

    /// From per-offset `(blocked-side rows, other-side rows)` pair lists; the order of pairs
    /// inside a bucket is their order in the offset's list.
    pub fn build<'a>(
        n_rows: usize,
        volume: usize,
        pairs: impl Fn(usize) -> (&'a [u32], &'a [u32]),
    ) -> Self {
        let block = Self::block_size(n_rows);
        let n_blocks = n_rows.div_ceil(block).max(1);
        let mut start = vec![0usize; n_blocks * volume + 1];
        for k in 0..volume {
            for &r in pairs(k).0 {
                start[(r as usize / block) * volume + k + 1] += 1;
            }
        }
        for i in 1..start.len() {
            start[i] += start[i - 1];
        }
        let total = start[start.len() - 1];
        let mut fill = start.clone();
        let (mut rows, mut others) = (vec![0u32; total], vec![0u32; total]);
        for k in 0..volume {
            let (rs, os) = pairs(k);
            for (&r, &o) in rs.iter().zip(os) {
                let b = (r as usize / block) * volume + k;
                rows[fill[b]] = r;
                others[fill[b]] = o;
                fill[b] += 1;
            }
        }
        Self { block, n_rows, volume, start, rows, others }
    }

    /// Number of row blocks.
    pub fn n_blocks(&self) -> usize {
        (self.start.len() - 1) / self.volume.max(1)
    }

    /// `(blocked-side rows, other-side rows)` of offset `k` in block `b` (global row indices).
    pub fn bucket(&self, b: usize, k: usize) -> (&[u32], &[u32]) {
        let i = b * self.volume + k;
        let r = self.start[i]..self.start[i + 1];
        (&self.rows[r.clone()], &self.others[r])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_pair_lands_in_its_block_once() {
        // Two offsets over 700 rows (3 blocks of 256): offset 0 pairs each row with itself,
        // offset 1 every third row with the row 5 above it.
        let ins0: Vec<u32> = (0..700).collect();
        let outs1: Vec<u32> = (0..695).step_by(3).collect();
        let ins1: Vec<u32> = outs1.iter().map(|r| r + 5).collect();
        let b = Buckets::build(700, 2, |k| {
            if k == 0 {
                (&ins0[..], &ins0[..])
            } else {
                (&outs1[..], &ins1[..])
            }
        });
        assert_eq!(b.block, 256);
        assert_eq!(b.n_blocks(), 3);
        let mut seen = 0;
        for blk in 0..3 {
            for k in 0..2 {
                let (rows, others) = b.bucket(blk, k);
                assert!(rows.iter().all(|&r| r as usize / 256 == blk), "row outside its block");
                assert!(rows.windows(2).all(|w| w[0] < w[1]), "pair order kept");
                for (&r, &o) in rows.iter().zip(others) {
                    assert_eq!(o, if k == 0 { r } else { r + 5 });
                }
                seen += rows.len();
            }
        }
        assert_eq!(seen, ins0.len() + outs1.len());
    }
}
