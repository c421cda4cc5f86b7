//! A uniform 2-D (bird's-eye) grid of target footprints, built once per revolution and walked
//! cell by cell, nearest first, along a column's horizontal direction.

/// Cells never smaller than this (m), and at most `MAX_CELLS` along either side.
const MIN_CELL: f64 = 4.0;
const MAX_CELLS: usize = 128;

pub struct BevGrid {
    x0: f64,
    y0: f64,
    cell: f64,
    nx: usize,
    ny: usize,
    /// Cell `c` holds `items[offsets[c]..offsets[c + 1]]`.
    offsets: Vec<u32>,
    items: Vec<u32>,
}

impl BevGrid {
    /// Item `i` goes into every cell its footprint `[xmin, ymin, xmax, ymax]` overlaps.
    pub fn new(footprints: &[[f64; 4]]) -> BevGrid {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for f in footprints {
            lo = [lo[0].min(f[0]), lo[1].min(f[1])];
            hi = [hi[0].max(f[2]), hi[1].max(f[3])];
        }
        if footprints.is_empty() {
            return BevGrid { x0: 0.0, y0: 0.0, cell: MIN_CELL, nx: 0, ny: 0, offsets: vec![0], items: vec![] };
        }
        let extent = (hi[0] - lo[0]).max(hi[1] - lo[1]);
        let cell = MIN_CELL.max(extent / MAX_CELLS as f64) * (1.0 + 1e-9);
        let nx = (((hi[0] - lo[0]) / cell).floor() as usize + 1).min(MAX_CELLS);
        let ny = (((hi[1] - lo[1]) / cell).floor() as usize + 1).min(MAX_CELLS);
        let mut g = BevGrid { x0: lo[0], y0: lo[1], cell, nx, ny, offsets: vec![0; nx * ny + 1], items: vec![] };
        let ranges: Vec<[usize; 4]> = footprints.iter().map(|f| [g.ix(f[0]), g.iy(f[1]), g.ix(f[2]), g.iy(f[3])]).collect();
        for r in &ranges {
            for y in r[1]..=r[3] {
                for x in r[0]..=r[2] {
                    g.offsets[y * nx + x + 1] += 1;
                }
            }
        }
        for c in 0..nx * ny {
            g.offsets[c + 1] += g.offsets[c];
        }
        let mut fill = g.offsets.clone();
        g.items = vec![0; g.offsets[nx * ny] as usize];
        for (i, r) in ranges.iter().enumerate() {
            for y in r[1]..=r[3] {
                for x in r[0]..=r[2] {
                    let c = y * nx + x;
                    g.items[fill[c] as usize] = i as u32;
                    fill[c] += 1;
                }
            }
        }
        g
    }

    fn ix(&self, x: f64) -> usize {
        (((x - self.x0) / self.cell).floor().max(0.0) as usize).min(self.nx - 1)
    }

    fn iy(&self, y: f64) -> usize {
        (((y - self.y0) / self.cell).floor().max(0.0) as usize).min(self.ny - 1)
    }

    /// Visit the cells the segment `p + t d`, `t` in `[0, t_max]`, crosses, in order of `t`, as
    /// `visit(items, t_enter)`; the walk stops when `visit` returns false. `d` need not be unit.
    pub fn walk(&self, p: [f64; 2], d: [f64; 2], t_max: f64, mut visit: impl FnMut(&[u32], f64) -> bool) {
        if self.nx == 0 {
            return;
        }
        let size = [self.nx as f64 * self.cell, self.ny as f64 * self.cell];
        let origin = [self.x0, self.y0];
        // Clip the segment to the grid's rectangle.
        let (mut ta, mut tb) = (0.0f64, t_max);
        for a in 0..2 {
            let (lo, hi) = (origin[a] - p[a], origin[a] + size[a] - p[a]);
            if d[a] == 0.0 {
                if lo > 0.0 || hi < 0.0 {
                    return;
                }
            } else {
                let (n, f) = if d[a] > 0.0 { (lo / d[a], hi / d[a]) } else { (hi / d[a], lo / d[a]) };
                ta = ta.max(n);
                tb = tb.min(f);
            }
        }
        if ta > tb {
            return;
        }
        let start = [p[0] + ta * d[0], p[1] + ta * d[1]];
        let mut cell = [self.ix(start[0]) as i64, self.iy(start[1]) as i64];
        let n = [self.nx as i64, self.ny as i64];
        let mut step = [0i64; 2];
        let mut t_next = [f64::INFINITY; 2];
        let mut t_delta = [f64::INFINITY; 2];
        for a in 0..2 {
            if d[a] > 0.0 {
                step[a] = 1;
                t_next[a] = (origin[a] + (cell[a] + 1) as f64 * self.cell - p[a]) / d[a];
                t_delta[a] = self.cell / d[a];
            } else if d[a] < 0.0 {
                step[a] = -1;
                t_next[a] = (origin[a] + cell[a] as f64 * self.cell - p[a]) / d[a];
                t_delta[a] = -self.cell / d[a];
            }
        }
        let mut t_enter = ta;
        loop {
            let c = (cell[1] * n[0] + cell[0]) as usize;
            let items = &self.items[self.offsets[c] as usize..self.offsets[c + 1] as usize];
            if !items.is_empty() && !visit(items, t_enter) {
                return;
            }
            let a = if t_next[0] < t_next[1] { 0 } else { 1 };
            t_enter = t_next[a];
            if t_enter > tb {
                return;
            }
            cell[a] += step[a];
            if cell[a] < 0 || cell[a] >= n[a] {
                return;
            }
            t_next[a] += t_delta[a];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every footprint a segment crosses is visited, none twice out of order.
    #[test]
    fn walk_finds_every_footprint_the_segment_crosses() {
        let boxes: Vec<[f64; 4]> = (0..40).map(|i| {
            let (x, y) = ((i * 37 % 101) as f64 - 50.0, (i * 53 % 97) as f64 - 48.0);
            [x, y, x + 1.0 + (i % 5) as f64, y + 2.0]
        }).collect();
        let g = BevGrid::new(&boxes);
        for k in 0..64 {
            let a = k as f64 * 0.098;
            let (p, d) = ([3.0, -2.0], [a.cos(), a.sin()]);
            let mut seen = std::collections::BTreeSet::new();
            let mut last = -1.0;
            g.walk(p, d, 80.0, |items, t| {
                assert!(t >= last);
                last = t;
                seen.extend(items.iter().copied());
                true
            });
            for (i, b) in boxes.iter().enumerate() {
                // Slab test of the segment against the footprint.
                let (mut t0, mut t1) = (0.0f64, 80.0f64);
                for ax in 0..2 {
                    let (n, f) = ((b[ax] - p[ax]) / d[ax], (b[ax + 2] - p[ax]) / d[ax]);
                    t0 = t0.max(n.min(f));
                    t1 = t1.min(n.max(f));
                }
                if t0 <= t1 {
                    assert!(seen.contains(&(i as u32)), "ray {k} misses box {i}");
                }
            }
        }
    }
}
