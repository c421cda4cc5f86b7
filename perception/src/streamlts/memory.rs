//! The memory queue of TempFusion (streamlts.md "Memory queue and time"): per agent, the top-K_q
//! queries of each of its last T frames (that frame's own current queries: a memory row is never
//! pushed again, so no entry outlives T frames), stored in the world frame with their embedding,
//! velocity, query timestamp tau and the frame's pose, and re-projected into the current frame
//! (`P_now^-1 P_then`) with their ages in seconds whenever they are read.

use super::frame_map::FrameMap;
use candle_core::Tensor;
use std::collections::{BTreeMap, VecDeque};

/// Which time the model is told an entry has (the paper's Table 2 "no point time" ablation).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AgeMode {
    /// `t_aligned - tau`, tau the query's own point time (paper Eq. 3).
    #[default]
    PointWise,
    /// `t_aligned - frame_time` of the frame the entry came from: one age per frame, never an
    /// absolute scene time.
    FrameWise,
}

impl AgeMode {
    /// The age of a query with point time `tau` from the frame aligned at `frame_time`, seen
    /// at `now` (seconds).
    pub fn age(self, now: f64, tau: f64, frame_time: f64) -> f64 {
        match self {
            AgeMode::PointWise => now - tau,
            AgeMode::FrameWise => now - frame_time,
        }
    }
}

/// The queries one frame pushed.
#[derive(Debug, Clone)]
pub struct MemoryFrame {
    /// `t_aligned` of the frame, absolute seconds.
    pub frame_time: f64,
    /// Its model frame -> world.
    pub model_to_world: FrameMap,
    /// Predicted centres, world frame.
    pub centres: Vec<[f64; 3]>,
    /// Where each entry's query was observed (at its tau), world frame.
    pub observed: Vec<[f64; 3]>,
    /// Predicted velocities, world frame, m/s.
    pub velocities: Vec<[f64; 2]>,
    /// Query timestamps, absolute seconds.
    pub taus: Vec<f64>,
    /// Predicted headings (BEV yaw), world frame.
    pub yaws: Vec<f64>,
    /// Embeddings `[K, D]` (detached or not, as the caller chose).
    pub embeddings: Tensor,
}

impl MemoryFrame {
    pub fn len(&self) -> usize {
        self.taus.len()
    }

    pub fn is_empty(&self) -> bool {
        self.taus.is_empty()
    }
}

/// One frame of memory as the current frame sees it.
#[derive(Debug, Clone)]
pub struct MemoryView {
    /// Centres in the current model frame.
    pub centres: Vec<[f64; 3]>,
    /// Observed query positions in the current model frame.
    pub observed: Vec<[f64; 3]>,
    /// Velocities in the current model frame.
    pub velocities: Vec<[f64; 2]>,
    /// Ages, seconds.
    pub ages: Vec<f64>,
    /// The entries' query timestamps (absolute seconds), whatever the age mode.
    pub taus: Vec<f64>,
    /// Headings in the current model frame.
    pub yaws: Vec<f64>,
    /// The relative pose `P_now^-1 P_then` (3x4, row-major), the same for every entry.
    pub relative_pose: [f64; 12],
    pub embeddings: Tensor,
}

/// The last `capacity` frames of one agent, newest first.
#[derive(Debug, Clone)]
pub struct MemoryQueue {
    capacity: usize,
    frames: VecDeque<MemoryFrame>,
}

impl MemoryQueue {
    pub fn new(capacity: usize) -> Self {
        MemoryQueue { capacity, frames: VecDeque::with_capacity(capacity + 1) }
    }

    /// Push the newest frame; the oldest beyond the capacity is dropped.
    pub fn push(&mut self, frame: MemoryFrame) {
        self.frames.push_front(frame);
        self.frames.truncate(self.capacity);
    }

    pub fn reset(&mut self) {
        self.frames.clear();
    }

    /// Frames held.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// The frames re-projected into the current model frame (`now_to_world`) at time `now`,
    /// newest (t-1) first.
    pub fn view(&self, now: f64, now_to_world: &FrameMap, mode: AgeMode) -> Vec<MemoryView> {
        let world_to_now = now_to_world.inverse();
        self.frames
            .iter()
            .map(|f| {
                let rel = world_to_now.then_after(&f.model_to_world);
                MemoryView {
                    centres: f.centres.iter().map(|&c| world_to_now.apply_point(c)).collect(),
                    observed: f.observed.iter().map(|&c| world_to_now.apply_point(c)).collect(),
                    velocities: f
                        .velocities
                        .iter()
                        .map(|v| {
                            let w = world_to_now.apply_vector([v[0], v[1], 0.0]);
                            [w[0], w[1]]
                        })
                        .collect(),
                    ages: f.taus.iter().map(|&tau| mode.age(now, tau, f.frame_time)).collect(),
                    taus: f.taus.clone(),
                    yaws: f.yaws.iter().map(|&y| world_to_now.apply_yaw(y)).collect(),
                    relative_pose: rel.rows_3x4(),
                    embeddings: f.embeddings.clone(),
                }
            })
            .collect()
    }
}

/// Every agent's memory, carried from frame to frame outside the model (the loop owns it).
#[derive(Debug, Clone)]
pub struct MemoryState {
    capacity: usize,
    agents: BTreeMap<String, MemoryQueue>,
}

impl MemoryState {
    /// `capacity` = T frames per agent.
    pub fn new(capacity: usize) -> Self {
        MemoryState { capacity, agents: BTreeMap::new() }
    }

    /// A window starts: every agent forgets.
    pub fn reset(&mut self) {
        self.agents.clear();
    }

    /// Agents not in `present` (out of range, or gone) lose their memory.
    pub fn retain_agents(&mut self, present: &[&str]) {
        self.agents.retain(|id, _| present.contains(&id.as_str()));
    }

    /// The agent's queue, created empty on first use.
    pub fn queue(&mut self, agent: &str) -> &mut MemoryQueue {
        let cap = self.capacity;
        self.agents.entry(agent.to_string()).or_insert_with(|| MemoryQueue::new(cap))
    }

    pub fn get(&self, agent: &str) -> Option<&MemoryQueue> {
        self.agents.get(agent)
    }

    pub fn agents(&self) -> impl Iterator<Item = &str> {
        self.agents.keys().map(|s| s.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::streamlts::frame_map::model_to_world;
    use crate::train::augment::Augmentation;
    use candle_core::{DType, Device};
    use rand::{Rng, SeedableRng};
    use sim::geometry::Pose;

    fn frame(t: f64, map: FrameMap, centres: Vec<[f64; 3]>, taus: Vec<f64>) -> MemoryFrame {
        let k = centres.len();
        MemoryFrame {
            frame_time: t,
            model_to_world: map,
            velocities: vec![[10.0, 0.0]; k],
            observed: centres.clone(),
            centres,
            yaws: vec![0.0; k],
            taus,
            embeddings: Tensor::zeros((k, 4), DType::F32, &Device::Cpu).unwrap(),
        }
    }

    /// Frames aligned at 3.4, 3.5, 3.6 s read at 3.7 s: frame-wise ages exactly 0.1, 0.2,
    /// 0.3 s; point-wise ages within the revolution (0.1 s) above them; never absolute times.
    #[test]
    fn ages_are_relative_to_now_in_both_modes() {
        let mut q = MemoryQueue::new(3);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        for t in [3.3, 3.4, 3.5, 3.6] {
            // Point times inside the revolution that ended at t.
            let taus: Vec<f64> = (0..5).map(|_| t - rng.random_range(0.0..0.1)).collect();
            q.push(frame(t, FrameMap::IDENTITY, vec![[0.0; 3]; 5], taus));
        }
        assert_eq!(q.len(), 3, "the oldest frame (3.3 s) is dropped");
        let now = 3.7;
        let fw = q.view(now, &FrameMap::IDENTITY, AgeMode::FrameWise);
        let pw = q.view(now, &FrameMap::IDENTITY, AgeMode::PointWise);
        for (j, want) in [0.1, 0.2, 0.3].into_iter().enumerate() {
            assert!(fw[j].ages.iter().all(|a| (a - want).abs() < 1e-9), "{:?}", fw[j].ages);
            assert!(pw[j].ages.iter().all(|a| *a >= want - 1e-9 && *a < want + 0.1));
            // Either way the entries keep their own query timestamps.
            assert_eq!(fw[j].taus, pw[j].taus);
            // Point-wise ages differ inside a frame; frame-wise ones do not.
            assert!(pw[j].ages.iter().any(|a| (a - pw[j].ages[0]).abs() > 1e-4));
        }
        q.reset();
        assert!(q.view(now, &FrameMap::IDENTITY, AgeMode::PointWise).is_empty());
    }

    /// A centre predicted in frame 1 lands in frame 2 at `P2^-1 P1 x`, with the ego moving and
    /// turning and the window augmented (the same augmentation on both frames); velocities
    /// turn with the frames and the relative pose is that map.
    #[test]
    fn reprojection_equals_p2_inverse_p1_also_under_augmentation() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        for case in 0..50 {
            let pose = |rng: &mut rand_chacha::ChaCha8Rng| Pose {
                x: rng.random_range(-50.0..50.0),
                y: rng.random_range(-50.0..50.0),
                z: rng.random_range(0.0..3.0),
                roll: rng.random_range(-0.05..0.05),
                pitch: rng.random_range(-0.05..0.05),
                yaw: rng.random_range(-3.0..3.0),
            };
            let (p1, p2) = (pose(&mut rng), pose(&mut rng));
            let aug =
                if case % 2 == 0 { Augmentation::sample(&mut rng) } else { Augmentation::IDENTITY };
            let (m1, m2) = (model_to_world(&p1, &aug), model_to_world(&p2, &aug));
            // A box centre in frame 1's augmented model frame, and its velocity there.
            let x1 = [rng.random_range(-30.0..30.0), rng.random_range(-30.0..30.0), -1.0];
            let v1 = [rng.random_range(-15.0..15.0), rng.random_range(-15.0..15.0)];
            // What the model stores: world coordinates.
            let world = m1.apply_point(x1);
            let vw = m1.apply_vector([v1[0], v1[1], 0.0]);
            let mut q = MemoryQueue::new(2);
            let y1: f64 = rng.random_range(-3.1..3.1);
            let mut f = frame(1.0, m1, vec![world], vec![0.95]);
            f.velocities = vec![[vw[0], vw[1]]];
            f.yaws = vec![m1.apply_yaw(y1)];
            q.push(f);
            let view = &q.view(1.1, &m2, AgeMode::PointWise)[0];
            // Independently: un-augment, sensor 1 -> world (sim's pose), world -> sensor 2,
            // augment.
            let am = FrameMap::from_augmentation(&aug);
            let s1 = am.inverse().apply_point(x1);
            let s2 = p2.inverse_transform_point(p1.transform_point(s1));
            let want = am.apply_point(s2);
            let got = view.centres[0];
            assert!((0..3).all(|i| (got[i] - want[i]).abs() < 1e-8), "{got:?} vs {want:?}");
            // A heading: the direction from the centre to a point 1 m ahead of it, both taken
            // the same way (BEV; roll and pitch tilt it by well under a degree).
            let ahead = [x1[0] + y1.cos(), x1[1] + y1.sin(), x1[2]];
            let a2 = am.apply_point(
                p2.inverse_transform_point(p1.transform_point(am.inverse().apply_point(ahead))),
            );
            let want_yaw = (a2[1] - want[1]).atan2(a2[0] - want[0]);
            let dy = sim::geometry::angle_diff(view.yaws[0], want_yaw);
            assert!(dy.abs() < 0.01, "yaw {} vs {want_yaw}", view.yaws[0]);
            // Velocity: the same linear maps, as a BEV vector in the world (its vertical part,
            // from roll and pitch, is not kept).
            let dv = am.inverse().apply_vector([v1[0], v1[1], 0.0]);
            let o = p1.transform_point([0.0; 3]);
            let dw = p1.transform_point(dv);
            let (wx, wy) = (dw[0] - o[0], dw[1] - o[1]);
            let v2 = am.apply_vector(p2.inverse_transform_point([p2.x + wx, p2.y + wy, p2.z]));
            assert!((view.velocities[0][0] - v2[0]).abs() < 1e-8);
            assert!((view.velocities[0][1] - v2[1]).abs() < 1e-8);
            // The relative pose applied to x1 is the same point.
            let e = view.relative_pose;
            let ex = [0, 1, 2].map(|i| {
                e[4 * i] * x1[0] + e[4 * i + 1] * x1[1] + e[4 * i + 2] * x1[2] + e[4 * i + 3]
            });
            assert!((0..3).all(|i| (ex[i] - want[i]).abs() < 1e-8));
        }
    }

    #[test]
    fn agents_out_of_range_and_new_windows_forget() {
        let mut s = MemoryState::new(3);
        s.queue("ego").push(frame(1.0, FrameMap::IDENTITY, vec![[0.0; 3]], vec![0.95]));
        s.queue("cav1").push(frame(1.0, FrameMap::IDENTITY, vec![[0.0; 3]], vec![0.95]));
        s.retain_agents(&["ego"]);
        assert_eq!(s.agents().collect::<Vec<_>>(), vec!["ego"]);
        assert_eq!(s.queue("cav1").len(), 0);
        s.reset();
        assert!(s.get("ego").is_none());
    }
}
