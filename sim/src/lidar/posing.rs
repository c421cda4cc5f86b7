//! Posing at a column's instant, cheaply and exactly: a track's samples that cover one
//! revolution (no search through the whole track per column), the box with its heading's sine
//! and cosine, and the sensor's frame (origin and rotation) at any instant of the revolution.
//! Every pose still comes from `trajectory::interpolate`, the one interpolation rule, on the
//! interval `Track::state_at` would choose; where a revolution is not covered by one span of a
//! track, `Track::state_at` itself is used.

use super::rig::{Mounting, SensorRig};
use crate::geometry::Box3;
use crate::trajectory::{interpolate, Track, TrajectoryError, TrajectoryStore};

/// A box posed at an instant, with `yaw.sin_cos()`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Posed {
    pub b: Box3,
    pub sin: f64,
    pub cos: f64,
}

impl Posed {
    #[inline(always)]
    pub fn new(b: Box3) -> Posed {
        let (sin, cos) = b.yaw.sin_cos();
        Posed { b, sin, cos }
    }
}

/// The samples of one track around `[t0, t1]`: intervals `i0 ..= i1`, all inside one span.
#[derive(Debug, Clone, Copy)]
pub struct TrackWindow {
    t0: f64,
    t1: f64,
    i0: usize,
    i1: usize,
}

/// The interval `Track::state_at` interpolates in at `t`: the last sample at or before `t`,
/// kept off the last sample.
fn interval(track: &Track, t: f64) -> usize {
    track.samples.partition_point(|s| s.t <= t).saturating_sub(1).min(track.samples.len() - 2)
}

impl TrackWindow {
    /// Some where the track is present without a gap from `t0` to beyond `t1`.
    pub fn new(track: &Track, step: f64, t0: f64, t1: f64) -> Option<TrackWindow> {
        if track.samples.len() < 2 || !(t0 <= t1) {
            return None;
        }
        let covered = track.spans(step).iter().any(|(a, b)| *a <= t0 && t1 < *b);
        covered.then(|| TrackWindow { t0, t1, i0: interval(track, t0), i1: interval(track, t1) })
    }

    /// The track's box at `t`, bit for bit `track.state_at(t, step).bbox` (None outside the window).
    #[inline(always)]
    pub fn bbox(&self, track: &Track, t: f64) -> Option<Box3> {
        if !(t >= self.t0 && t <= self.t1) {
            return None;
        }
        let s = &track.samples;
        let mut i = self.i0;
        while i < self.i1 && s[i + 1].t <= t {
            i += 1;
        }
        let p = interpolate(&s[i], &s[i + 1], t);
        let info = &track.info;
        Some(Box3 {
            x: p.x,
            y: p.y,
            z: p.z,
            l: info.length,
            w: info.width,
            h: info.height,
            yaw: p.yaw,
        })
    }
}

/// A track's box at `t`: through its window when `t` is inside, else `Track::state_at`.
#[inline(always)]
pub fn track_bbox(track: &Track, window: Option<&TrackWindow>, step: f64, t: f64) -> Option<Box3> {
    window.and_then(|w| w.bbox(track, t)).or_else(|| track.state_at(t, step).map(|s| s.bbox))
}

/// The sensor's optical centre and rotation (sensor to world, row-major) at an instant.
#[derive(Debug, Clone, Copy)]
pub struct Frame {
    pub origin: [f64; 3],
    pub rot: [[f64; 3]; 3],
}

impl Frame {
    #[inline(always)]
    pub fn rotate(&self, v: [f64; 3]) -> [f64; 3] {
        let r = &self.rot;
        let row = |a: usize| r[a][0] * v[0] + r[a][1] * v[1] + r[a][2] * v[2];
        [row(0), row(1), row(2)]
    }
}

fn matrix(iso: &nalgebra::Isometry3<f64>) -> [[f64; 3]; 3] {
    let m = iso.rotation.to_rotation_matrix();
    [0, 1, 2].map(|a| [0, 1, 2].map(|b| m[(a, b)]))
}

/// Where the sensor is during one revolution: `SensorRig::pose_at` as a frame, with the carrier
/// posed through its window and the mount's transform computed once.
pub enum SensorPath {
    Fixed(Frame),
    Carrier { id: u32, window: Option<TrackWindow>, mount: Frame },
}

impl SensorPath {
    pub fn new(rig: &SensorRig, store: &TrajectoryStore, t0: f64, t1: f64) -> SensorPath {
        match rig.mounting {
            Mounting::Fixed(p) => {
                let iso = p.isometry();
                SensorPath::Fixed(Frame { origin: [p.x, p.y, p.z], rot: matrix(&iso) })
            }
            Mounting::Carrier(id) => {
                let iso = rig.mount.isometry();
                let t = iso.translation.vector;
                let mount = Frame { origin: [t.x, t.y, t.z], rot: matrix(&iso) };
                let window = store
                    .track(id)
                    .ok()
                    .and_then(|tr| TrackWindow::new(tr, store.step_length, t0, t1));
                SensorPath::Carrier { id, window, mount }
            }
        }
    }

    /// The frame at `t` (the carrier's ground frame at `t` composed with the mount).
    #[inline(always)]
    pub fn frame_at(&self, store: &TrajectoryStore, t: f64) -> Result<Frame, TrajectoryError> {
        match self {
            SensorPath::Fixed(f) => Ok(*f),
            SensorPath::Carrier { id, window, mount } => {
                let track = store.track(*id)?;
                let b = match window.as_ref().and_then(|w| w.bbox(track, t)) {
                    Some(b) => b,
                    None => store.state_at(*id, t)?.bbox,
                };
                let (s, c) = b.yaw.sin_cos();
                let z = |v: [f64; 3]| [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]];
                let o = z(mount.origin);
                let m = &mount.rot;
                let col = |k: usize| z([m[0][k], m[1][k], m[2][k]]);
                let cols = [col(0), col(1), col(2)];
                Ok(Frame {
                    origin: [b.x + o[0], b.y + o[1], b.z - b.h / 2.0 + o[2]],
                    rot: [
                        [cols[0][0], cols[1][0], cols[2][0]],
                        [cols[0][1], cols[1][1], cols[2][1]],
                        [cols[0][2], cols[1][2], cols[2][2]],
                    ],
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::{ObjectClass, ObjectInfo, Sample};

    fn store() -> TrajectoryStore {
        let mut st = TrajectoryStore::new(0.05);
        for k in 0..200 {
            let t = k as f64 * 0.05;
            // A gap from 4 s to 5 s; yaw crossing +-pi.
            if (4.0..5.0).contains(&t) {
                continue;
            }
            let info = |id| ObjectInfo {
                id,
                name: "a".into(),
                class: ObjectClass::Car,
                vclass: "passenger".into(),
                type_id: "t".into(),
                length: 4.5,
                width: 1.8,
                height: 1.5,
            };
            st.record(
                t,
                info,
                "a",
                Sample {
                    t,
                    x: 3.0 * t,
                    y: (t * 0.7).sin() * 5.0,
                    z: 0.75,
                    yaw: crate::geometry::wrap_angle(3.0 + 0.4 * t),
                    speed: 3.0,
                },
            );
        }
        st
    }

    #[test]
    fn window_poses_equal_state_at_bit_for_bit() {
        let st = store();
        let tr = &st.tracks[0];
        let mut windows = 0;
        for r in 0..90 {
            let (t0, t1) = (0.0137 + r as f64 * 0.1, 0.0137 + (r + 1) as f64 * 0.1);
            let Some(w) = TrackWindow::new(tr, st.step_length, t0, t1) else {
                assert!((3.8..5.1).contains(&t1), "no window at {t0}");
                continue;
            };
            windows += 1;
            for j in 0..=64 {
                let t = t0 + (t1 - t0) * j as f64 / 64.0;
                assert_eq!(
                    w.bbox(tr, t),
                    tr.state_at(t, st.step_length).map(|s| s.bbox),
                    "t = {t}"
                );
            }
            // Sample instants themselves.
            for s in tr.samples.iter().filter(|s| s.t >= t0 && s.t <= t1) {
                assert_eq!(w.bbox(tr, s.t), tr.state_at(s.t, st.step_length).map(|s| s.bbox));
            }
            assert_eq!(w.bbox(tr, t1 + 1e-6), None);
        }
        assert!(windows > 70, "{windows}");
    }

    #[test]
    fn carrier_frame_is_the_rigs_pose() {
        let st = store();
        let spec = super::super::preset::SensorSpec::preset(crate::scenario::SensorPreset::Vlp16);
        let mount =
            crate::geometry::Pose { x: 0.7, y: -0.2, z: 1.9, roll: 0.02, pitch: -0.05, yaw: 0.3 };
        let rig = SensorRig {
            agent: "a".into(),
            kind: crate::scenario::AgentKind::Cav,
            index: 0,
            spec,
            mount,
            mounting: Mounting::Carrier(1),
            phase: 0.0,
        };
        let path = SensorPath::new(&rig, &st, 1.0, 1.1);
        for t in [1.0, 1.03, 1.0999, 4.5] {
            let Ok(p) = rig.pose_at(&st, t) else {
                assert!(path.frame_at(&st, t).is_err());
                continue;
            };
            let f = path.frame_at(&st, t).unwrap();
            let iso = p.isometry();
            assert!((0..3).all(|a| (f.origin[a] - [p.x, p.y, p.z][a]).abs() < 1e-12));
            for v in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.3, -0.5, 0.8]] {
                let want = iso.rotation * nalgebra::Vector3::from(v);
                let got = f.rotate(v);
                assert!((0..3).all(|a| (got[a] - want[a]).abs() < 1e-12), "{got:?} {want:?}");
            }
        }
    }
}
