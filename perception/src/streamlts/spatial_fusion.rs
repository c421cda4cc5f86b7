//! SpatialFusion at the ego (streamlts.md step 7): the union of every agent's query cells,
//! each agent's TempFusion features zero-padded onto it, and per cell a parameter-free
//! attention across agents, `softmax(q k^T / sqrt(d)) v` with q = the ego's feature and
//! k = v = the agents' features there (only the agents present there, unless the config asks
//! for the zero-padded keys of streamlts.md as written), or Fcooper's max-out over the agents
//! there (`streamlts.spatial_fusion: maxout`, the Table 1 baseline); GQDet detects on the result.

use super::config::{SpatialFusionKind, SpatialKeys};
use crate::heads::center_head::{CenterHead, CenterHeadConfig, HeadOutput};
use crate::nn::softmax_last_dim;
use candle_core::{DType, Result, Tensor};
use candle_nn::VarBuilder;
use std::collections::BTreeMap;

/// One agent's contribution: TempFusion's output rows in the ego's model frame.
#[derive(Clone, Copy)]
pub struct SharedQueries<'a> {
    /// `[K, D]`.
    pub features: &'a Tensor,
    pub centres: &'a [[f64; 2]],
    /// LQDet scores: where several of the agent's queries fall into one cell, the best stays.
    pub scores: &'a [f64],
    /// Reference headings of the rows when QDet's yaw codes are relative (shared with them).
    pub ref_yaws: Option<&'a [f64]>,
}

impl SharedQueries<'_> {
    /// What the agent sends the ego per frame: per query its features, BEV position and (with
    /// relative yaw codes) reference heading, f32.
    pub fn bytes(&self) -> usize {
        let per_query = self.features.dims()[1] + 2 + usize::from(self.ref_yaws.is_some());
        self.centres.len() * per_query * std::mem::size_of::<f32>()
    }
}

/// The union of the agents' query cells: a location per cell, its reference position (the
/// ego's query there, else the best-scoring cooperator's), and per agent which of its rows sits
/// there (None = zero padding).
#[derive(Debug, Clone, PartialEq)]
pub struct QueryUnion {
    pub centres: Vec<[f64; 2]>,
    /// The reference heading of each location (that of the row it sits at), where the agents'
    /// codes have references.
    pub ref_yaws: Option<Vec<f64>>,
    pub rows: Vec<Vec<Option<usize>>>,
}

/// Cells of side `cell` metres (the stride-2 grid, 0.8 m): queries of different agents in one
/// cell are one location.
pub fn query_union(agents: &[SharedQueries], cell: f64) -> QueryUnion {
    let key = |p: [f64; 2]| ((p[0] / cell).floor() as i64, (p[1] / cell).floor() as i64);
    let mut cells: BTreeMap<(i64, i64), Vec<Option<usize>>> = BTreeMap::new();
    for (a, q) in agents.iter().enumerate() {
        for (i, &p) in q.centres.iter().enumerate() {
            let slot = &mut cells.entry(key(p)).or_insert_with(|| vec![None; agents.len()])[a];
            if slot.is_none_or(|j| q.scores[i] > q.scores[j]) {
                *slot = Some(i);
            }
        }
    }
    // Each location's reference position (what GQDet's codes are relative to): the ego's
    // query there, else the best-scoring cooperator's. Not the cell's centre: the fused feature
    // describes its queries relative to their own positions, and a cell centre up to 0.4 m away
    // in x and y would be an offset the feature cannot know.
    let rows: Vec<Vec<Option<usize>>> = cells.into_values().collect();
    let reference: Vec<(usize, usize)> = rows
        .iter()
        .map(|r| {
            let (a, i) = match r[0] {
                Some(i) => (0, i),
                None => r
                    .iter()
                    .enumerate()
                    .filter_map(|(a, i)| i.map(|i| (a, i)))
                    .max_by(|x, y| {
                        agents[x.0].scores[x.1]
                            .total_cmp(&agents[y.0].scores[y.1])
                            .then(y.0.cmp(&x.0))
                    })
                    .expect("a cell holds at least one query"),
            };
            (a, i)
        })
        .collect();
    let centres = reference.iter().map(|&(a, i)| agents[a].centres[i]).collect();
    let ref_yaws = agents
        .iter()
        .all(|q| q.ref_yaws.is_some())
        .then(|| reference.iter().map(|&(a, i)| agents[a].ref_yaws.expect("checked")[i]).collect());
    QueryUnion { centres, ref_yaws, rows }
}

/// The fused queries and GQDet's outputs at the union's reference positions.
pub struct FusedQueries {
    pub union: QueryUnion,
    /// `[U, D]`.
    pub features: Tensor,
    pub head: HeadOutput,
}

pub struct SpatialFusion {
    cell: f64,
    keys: SpatialKeys,
    kind: SpatialFusionKind,
    gqdet: CenterHead,
}

impl SpatialFusion {
    pub fn new(
        vb: VarBuilder,
        d_model: usize,
        qdet: &CenterHeadConfig,
        cell: f64,
        keys: SpatialKeys,
    ) -> Result<Self> {
        let gqdet = CenterHead::new(d_model, qdet, vb.pp("gqdet"))?;
        Ok(SpatialFusion { cell, keys, kind: SpatialFusionKind::Attention, gqdet })
    }

    /// With `kind`'s combination of the agents (attention unless told).
    pub fn with_kind(mut self, kind: SpatialFusionKind) -> Self {
        self.kind = kind;
        self
    }

    /// `agents[0]` is the ego.
    pub fn forward(&self, agents: &[SharedQueries]) -> Result<FusedQueries> {
        let union = query_union(agents, self.cell);
        let features = match self.kind {
            SpatialFusionKind::Attention => fuse(agents, &union, self.keys)?,
            SpatialFusionKind::Maxout => maxout(agents, &union)?,
        };
        Ok(FusedQueries { head: self.gqdet.forward(&features)?, features, union })
    }
}

/// Each agent's rows gathered onto the union's locations, `pad` where it has none: `[U, D]` each.
fn gather_onto(agents: &[SharedQueries], union: &QueryUnion, pad: f64) -> Result<Vec<Tensor>> {
    let first = agents.first().ok_or_else(|| candle_core::Error::msg("no agent to fuse"))?;
    let (dev, d) = (first.features.device(), first.features.dims()[1]);
    let u = union.centres.len();
    agents
        .iter()
        .enumerate()
        .map(|(a, q)| {
            let k = q.centres.len();
            let pad_row = (Tensor::ones((1, d), q.features.dtype(), dev)? * pad)?;
            let table = Tensor::cat(&[q.features, &pad_row], 0)?;
            let idx: Vec<u32> = union.rows.iter().map(|r| r[a].unwrap_or(k) as u32).collect();
            table.index_select(&Tensor::from_vec(idx, u, dev)?, 0)
        })
        .collect()
}

/// Fcooper's max-out: per location the element-wise maximum over the agents with a query
/// there (an absent agent's row is padded far below any feature, so it never wins), `[U, D]`.
pub fn maxout(agents: &[SharedQueries], union: &QueryUnion) -> Result<Tensor> {
    let padded = gather_onto(agents, union, -1e30)?;
    Tensor::stack(&padded, 1)?.max(1)
}

/// The per-location attention across agents, `[U, D]`.
pub fn fuse(agents: &[SharedQueries], union: &QueryUnion, keys: SpatialKeys) -> Result<Tensor> {
    let first = agents.first().ok_or_else(|| candle_core::Error::msg("no agent to fuse"))?;
    let (dev, d) = (first.features.device(), first.features.dims()[1]);
    let u = union.centres.len();
    // Each agent's rows gathered onto the union, a zero row appended for the padding.
    let padded = gather_onto(agents, union, 0.0)?;
    let kv = Tensor::stack(&padded, 1)?; // [U, N, D]
    let q = padded[0].unsqueeze(1)?; // [U, 1, D]
    let mut scores = (q.matmul(&kv.transpose(1, 2)?.contiguous()?)? / (d as f64).sqrt())?
        .to_dtype(DType::F32)?;
    if keys == SpatialKeys::Masked {
        // An absent agent's key gets -1e9: its softmax weight is exactly 0.
        let n = agents.len();
        let bias: Vec<f32> = union
            .rows
            .iter()
            .flat_map(|r| r.iter().map(|i| if i.is_some() { 0.0 } else { -1e9 }))
            .collect();
        scores = scores.broadcast_add(&Tensor::from_vec(bias, (u, 1, n), dev)?)?;
    }
    let w = softmax_last_dim(&scores)?;
    w.matmul(&kv)?.squeeze(1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    fn t(rows: &[[f32; 2]]) -> Tensor {
        Tensor::from_vec(rows.concat(), (rows.len(), 2), &Device::Cpu).unwrap()
    }

    #[test]
    fn union_pads_and_attention_weighs_by_agreement_with_the_ego() {
        let ego_f = t(&[[4.0, 0.0], [1.0, 1.0]]);
        let coop_f = t(&[[4.0, 0.0], [-4.0, 0.0], [0.0, 3.0]]);
        let ego_c = [[0.1, 0.1], [5.0, 5.0]];
        // The cooperator's first two queries share the ego's first cell (the better stays),
        // the third is a cell the ego lacks.
        let coop_c = [[0.3, 0.5], [0.2, 0.2], [9.0, 9.0]];
        let agents = [
            SharedQueries {
                features: &ego_f,
                centres: &ego_c,
                scores: &[0.9, 0.8],
                ref_yaws: Some(&[0.5, 1.0]),
            },
            SharedQueries {
                features: &coop_f,
                centres: &coop_c,
                scores: &[0.7, 0.2, 0.6],
                ref_yaws: Some(&[-0.5, -1.0, 2.0]),
            },
        ];
        let un = query_union(&agents, 0.8);
        // Each location sits at the ego's query there, else at the best cooperator's.
        let want = [[0.1, 0.1], [5.0, 5.0], [9.0, 9.0]];
        assert!(
            un.centres.len() == 3
                && (0..3).all(|i| (0..2).all(|k| (un.centres[i][k] - want[i][k]).abs() < 1e-9))
        );
        assert_eq!(un.rows, vec![vec![Some(0), Some(0)], vec![Some(1), None], vec![None, Some(2)]]);
        // Each location's reference heading is that of the row it sits at.
        assert_eq!(un.ref_yaws, Some(vec![0.5, 1.0, 2.0]));
        let f: Vec<Vec<f32>> =
            fuse(&agents, &un, SpatialKeys::ZeroPadded).unwrap().to_vec2().unwrap();
        // Cell 0: both agents agree: the same feature.
        assert!((f[0][0] - 4.0).abs() < 1e-5 && f[0][1].abs() < 1e-5);
        // Cell 1: the ego's feature against a zero pad: softmax([2, 0]/sqrt 2) weights.
        let w = 1.0 / (1.0 + (-(2.0f32) / 2f32.sqrt()).exp());
        assert!((f[1][0] - w).abs() < 1e-5 && (f[1][1] - w).abs() < 1e-5, "{:?}", f[1]);
        // Cell 2: only the cooperator sees it; the ego's zero query weighs both equally.
        assert!((f[2][1] - 1.5).abs() < 1e-5 && f[2][0].abs() < 1e-5);
        // Masked keys: the absent agent takes no weight. Cell 0 is unchanged, cell 1 is the
        // ego's own feature, cell 2 the cooperator's whole.
        let m: Vec<Vec<f32>> = fuse(&agents, &un, SpatialKeys::Masked).unwrap().to_vec2().unwrap();
        assert!((m[0][0] - 4.0).abs() < 1e-5 && m[0][1].abs() < 1e-5);
        assert!((m[1][0] - 1.0).abs() < 1e-5 && (m[1][1] - 1.0).abs() < 1e-5, "{:?}", m[1]);
        assert!((m[2][1] - 3.0).abs() < 1e-5 && m[2][0].abs() < 1e-5, "{:?}", m[2]);
        assert_eq!(agents[1].bytes(), 3 * (2 + 2 + 1) * 4);
        // Max-out: cell 0 the element-wise maximum of both, cells 1 and 2 the one agent's row
        // whole (the pad never wins, also where every feature is negative).
        let x: Vec<Vec<f32>> = maxout(&agents, &un).unwrap().to_vec2().unwrap();
        assert_eq!(x, vec![vec![4.0, 0.0], vec![1.0, 1.0], vec![0.0, 3.0]]);
        let neg = (ego_f.clone() - 10.0).unwrap();
        let agents_neg = [SharedQueries { features: &neg, ..agents[0] }, agents[1]];
        let y: Vec<Vec<f32>> = maxout(&agents_neg, &un).unwrap().to_vec2().unwrap();
        assert_eq!(y, vec![vec![4.0, 0.0], vec![-9.0, -9.0], vec![0.0, 3.0]]);
    }

    /// Max-out passes gradient to the winning agent's element only.
    #[test]
    fn maxout_gradient_goes_to_the_maximum() {
        let ego = candle_core::Var::from_tensor(&t(&[[1.0, 5.0]])).unwrap();
        let coop = candle_core::Var::from_tensor(&t(&[[3.0, 2.0]])).unwrap();
        let agents = [
            SharedQueries {
                features: ego.as_tensor(),
                centres: &[[0.1, 0.1]],
                scores: &[0.9],
                ref_yaws: None,
            },
            SharedQueries {
                features: coop.as_tensor(),
                centres: &[[0.2, 0.2]],
                scores: &[0.8],
                ref_yaws: None,
            },
        ];
        let un = query_union(&agents, 0.8);
        let g = maxout(&agents, &un).unwrap().sum_all().unwrap().backward().unwrap();
        let ge: Vec<Vec<f32>> = g.get(ego.as_tensor()).unwrap().to_vec2().unwrap();
        let gc: Vec<Vec<f32>> = g.get(coop.as_tensor()).unwrap().to_vec2().unwrap();
        assert_eq!((ge, gc), (vec![vec![0.0, 1.0]], vec![vec![1.0, 0.0]]));
    }
}
