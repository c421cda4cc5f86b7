//! The trajectory store: every object's sampled states, and the ONE interpolation rule
//! (position linear in t, yaw along the shortest arc) that poses objects for ray casting and
//! produces ground truth alike. Nothing else in the project interpolates poses.

use crate::geometry::{angle_diff, wrap_angle, Box3};
use serde::{Deserialize, Serialize};

/// What kind of road user an object is (from SUMO's vClass).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "lowercase")]
pub enum ObjectClass {
    Car,
    Truck,
    Bus,
    Motorcycle,
    Bicycle,
    Pedestrian,
}

impl ObjectClass {
    pub fn from_vclass(vclass: &str) -> ObjectClass {
        match vclass {
            "truck" | "trailer" | "delivery" => ObjectClass::Truck,
            "bus" | "coach" | "tram" | "rail_urban" => ObjectClass::Bus,
            "motorcycle" | "moped" => ObjectClass::Motorcycle,
            "bicycle" => ObjectClass::Bicycle,
            "pedestrian" => ObjectClass::Pedestrian,
            _ => ObjectClass::Car,
        }
    }

    /// Pedestrians and cyclists: their own score group, never scored as vehicles.
    pub fn is_vru(self) -> bool {
        matches!(self, ObjectClass::Pedestrian | ObjectClass::Bicycle)
    }

    pub fn as_str(&self) -> &'static str {
        match self {
            ObjectClass::Car => "car",
            ObjectClass::Truck => "truck",
            ObjectClass::Bus => "bus",
            ObjectClass::Motorcycle => "motorcycle",
            ObjectClass::Bicycle => "bicycle",
            ObjectClass::Pedestrian => "pedestrian",
        }
    }
}

/// The classes a score counts (conventions.md "Detection scoring"): `vehicle` (car, truck, bus,
/// motorcycle: the paper's default), `vru` (vulnerable road users: pedestrian, bicycle) or `all`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ClassGroup {
    #[default]
    Vehicle,
    Vru,
    All,
}

impl ClassGroup {
    pub const ALL: [ClassGroup; 3] = [ClassGroup::Vehicle, ClassGroup::Vru, ClassGroup::All];

    pub fn contains(self, class: ObjectClass) -> bool {
        match self {
            ClassGroup::Vehicle => !class.is_vru(),
            ClassGroup::Vru => class.is_vru(),
            ClassGroup::All => true,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            ClassGroup::Vehicle => "vehicle",
            ClassGroup::Vru => "vru",
            ClassGroup::All => "all",
        }
    }
}

impl std::str::FromStr for ClassGroup {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        ClassGroup::ALL
            .into_iter()
            .find(|g| g.name() == s)
            .ok_or_else(|| format!("unknown class group {s:?}: expected vehicle, vru or all"))
    }
}

/// Numeric object id: 1, 2, ... in order of first appearance (0 means static geometry).
pub type ObjectId = u32;

/// Static facts about one object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectInfo {
    pub id: ObjectId,
    /// The traffic source's id (SUMO vehicle or person id).
    pub name: String,
    pub class: ObjectClass,
    /// SUMO vClass and vehicle type, kept for mesh choice and export.
    pub vclass: String,
    pub type_id: String,
    pub length: f64,
    pub width: f64,
    pub height: f64,
}

/// One sampled state: box centre (world), yaw, speed along the heading.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    pub t: f64,
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub yaw: f64,
    pub speed: f64,
}

/// Something that happened to an object during the run (recorded, never silently dropped).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    pub t: f64,
    pub name: String,
    pub kind: EventKind,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    Departed,
    Arrived,
    TeleportStart,
    TeleportEnd,
    Collision,
}

/// An object's state at any time inside its span.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectState {
    pub bbox: Box3,
    /// World velocity [vx, vy] in m/s (the derivative of the interpolation rule).
    pub velocity: [f64; 2],
    pub speed: f64,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TrajectoryError {
    #[error("unknown object id {0}")]
    UnknownObject(ObjectId),
    #[error("object {name} (id {id}) is not present at t={t:.4} s (it is present in {spans})")]
    NotPresent { id: ObjectId, name: String, t: f64, spans: String },
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Track {
    pub info: ObjectInfo,
    pub samples: Vec<Sample>,
}

/// All objects' sampled states for one run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TrajectoryStore {
    /// Sampling interval of the traffic source (s); samples further apart than 1.5 steps
    /// bound a gap (a teleport) in which the object is absent.
    pub step_length: f64,
    pub t_start: f64,
    pub t_end: f64,
    /// `tracks[id - 1]`.
    pub tracks: Vec<Track>,
    pub events: Vec<Event>,
    #[serde(skip)]
    by_name: std::collections::HashMap<String, ObjectId>,
}

/// THE interpolation rule: position linear in t, yaw along the shortest arc.
#[inline]
pub fn interpolate(a: &Sample, b: &Sample, t: f64) -> Sample {
    let dt = b.t - a.t;
    let s = if dt > 0.0 { ((t - a.t) / dt).clamp(0.0, 1.0) } else { 0.0 };
    Sample {
        t,
        x: a.x + s * (b.x - a.x),
        y: a.y + s * (b.y - a.y),
        z: a.z + s * (b.z - a.z),
        yaw: wrap_angle(a.yaw + s * angle_diff(a.yaw, b.yaw)),
        speed: a.speed + s * (b.speed - a.speed),
    }
}

impl Track {
    fn gap_limit(step: f64) -> f64 {
        1.5 * step + 1e-9
    }

    /// Contiguous spans `[t0, t1]` in which the object is present.
    pub fn spans(&self, step: f64) -> Vec<(f64, f64)> {
        let mut spans = Vec::new();
        let Some(first) = self.samples.first() else { return spans };
        let mut start = first.t;
        for w in self.samples.windows(2) {
            if w[1].t - w[0].t > Self::gap_limit(step) {
                spans.push((start, w[0].t));
                start = w[1].t;
            }
        }
        spans.push((start, self.samples.last().unwrap().t));
        spans
    }

    /// State at time t, or None where the object is absent.
    pub fn state_at(&self, t: f64, step: f64) -> Option<ObjectState> {
        let s = &self.samples;
        let (first, last) = (s.first()?, s.last()?);
        if t < first.t - 1e-9 || t > last.t + 1e-9 {
            return None;
        }
        if s.len() == 1 {
            let (sn, cs) = first.yaw.sin_cos();
            return Some(self.state(first, [first.speed * cs, first.speed * sn]));
        }
        // Index of the interval [i, i+1] containing t (the last interval for t == last.t).
        let i = match s.binary_search_by(|p| p.t.total_cmp(&t)) {
            Ok(i) => i.min(s.len() - 2),
            Err(i) => i.saturating_sub(1).min(s.len() - 2),
        };
        let (a, b) = (&s[i], &s[i + 1]);
        let dt = b.t - a.t;
        if dt > Self::gap_limit(step) {
            // Inside a gap: present only at its ends.
            if (t - a.t).abs() <= 1e-9 {
                return Some(self.state(a, self.velocity_near(i, step)));
            }
            if (t - b.t).abs() <= 1e-9 {
                return Some(self.state(b, self.velocity_near(i + 1, step)));
            }
            return None;
        }
        let p = interpolate(a, b, t);
        Some(self.state(&p, [(b.x - a.x) / dt, (b.y - a.y) / dt]))
    }

    /// Velocity at sample i from its neighbour inside the same span, else from speed and yaw.
    fn velocity_near(&self, i: usize, step: f64) -> [f64; 2] {
        let s = &self.samples;
        let lim = Self::gap_limit(step);
        let pair = if i + 1 < s.len() && s[i + 1].t - s[i].t <= lim {
            Some((&s[i], &s[i + 1]))
        } else if i > 0 && s[i].t - s[i - 1].t <= lim {
            Some((&s[i - 1], &s[i]))
        } else {
            None
        };
        match pair {
            Some((a, b)) => [(b.x - a.x) / (b.t - a.t), (b.y - a.y) / (b.t - a.t)],
            None => {
                let (sn, cs) = s[i].yaw.sin_cos();
                [s[i].speed * cs, s[i].speed * sn]
            }
        }
    }

    fn state(&self, p: &Sample, velocity: [f64; 2]) -> ObjectState {
        let i = &self.info;
        ObjectState {
            bbox: Box3 { x: p.x, y: p.y, z: p.z, l: i.length, w: i.width, h: i.height, yaw: p.yaw },
            velocity,
            speed: p.speed,
        }
    }
}

impl TrajectoryStore {
    pub fn new(step_length: f64) -> Self {
        TrajectoryStore {
            step_length,
            t_start: f64::NAN,
            t_end: f64::NAN,
            tracks: vec![],
            events: vec![],
            by_name: Default::default(),
        }
    }

    pub fn track(&self, id: ObjectId) -> Result<&Track, TrajectoryError> {
        id.checked_sub(1)
            .and_then(|i| self.tracks.get(i as usize))
            .ok_or(TrajectoryError::UnknownObject(id))
    }

    pub fn id_of(&self, name: &str) -> Option<ObjectId> {
        match self.by_name.get(name) {
            Some(id) => Some(*id),
            None => self.tracks.iter().find(|t| t.info.name == name).map(|t| t.info.id),
        }
    }

    /// The state of object `id` at time `t`, with a clear error where it is absent.
    pub fn state_at(&self, id: ObjectId, t: f64) -> Result<ObjectState, TrajectoryError> {
        let track = self.track(id)?;
        track.state_at(t, self.step_length).ok_or_else(|| TrajectoryError::NotPresent {
            id,
            name: track.info.name.clone(),
            t,
            spans: track
                .spans(self.step_length)
                .iter()
                .map(|(a, b)| format!("[{a:.3}, {b:.3}]"))
                .collect::<Vec<_>>()
                .join(", "),
        })
    }

    /// Every object present at time `t`, in id order.
    pub fn objects_at(&self, t: f64) -> Vec<(&ObjectInfo, ObjectState)> {
        self.tracks
            .iter()
            .filter_map(|tr| tr.state_at(t, self.step_length).map(|s| (&tr.info, s)))
            .collect()
    }

    /// Append one step's observations (called by the traffic loop, in time order).
    pub fn record(
        &mut self,
        t: f64,
        info: impl FnOnce(ObjectId) -> ObjectInfo,
        name: &str,
        sample: Sample,
    ) -> ObjectId {
        if self.t_start.is_nan() {
            self.t_start = t;
        }
        self.t_end = t;
        let id = match self.by_name.get(name) {
            Some(id) => *id,
            None => {
                let id = self.tracks.len() as ObjectId + 1;
                self.tracks.push(Track { info: info(id), samples: vec![] });
                self.by_name.insert(name.to_string(), id);
                id
            }
        };
        self.tracks[id as usize - 1].samples.push(sample);
        id
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn s(t: f64, x: f64, yaw: f64) -> Sample {
        Sample { t, x, y: 0.0, z: 0.75, yaw, speed: 10.0 }
    }

    #[test]
    fn yaw_takes_shortest_arc_across_pi() {
        let p = interpolate(&s(0.0, 0.0, PI - 0.1), &s(1.0, 0.0, -PI + 0.1), 0.5);
        assert!((p.yaw.abs() - PI).abs() < 1e-12, "{}", p.yaw);
        let q = interpolate(&s(0.0, 0.0, PI - 0.1), &s(1.0, 0.0, -PI + 0.1), 0.25);
        assert!((q.yaw - (PI - 0.05)).abs() < 1e-12, "{}", q.yaw);
    }

    fn info(id: ObjectId) -> ObjectInfo {
        ObjectInfo {
            id,
            name: "v".into(),
            class: ObjectClass::Car,
            vclass: "passenger".into(),
            type_id: "car".into(),
            length: 4.0,
            width: 1.8,
            height: 1.5,
        }
    }

    #[test]
    fn a_teleport_gap_is_absent_not_interpolated() {
        let mut st = TrajectoryStore::new(0.1);
        for (t, x) in [(0.0, 0.0), (0.1, 1.0), (0.2, 2.0), (5.0, 300.0), (5.1, 301.0)] {
            st.record(t, info, "v", s(t, x, 0.0));
        }
        assert_eq!(st.track(1).unwrap().spans(0.1), vec![(0.0, 0.2), (5.0, 5.1)]);
        assert!((st.state_at(1, 0.15).unwrap().bbox.x - 1.5).abs() < 1e-12);
        assert!((st.state_at(1, 0.15).unwrap().velocity[0] - 10.0).abs() < 1e-9);
        let err = st.state_at(1, 2.0).unwrap_err();
        assert!(
            matches!(err, TrajectoryError::NotPresent { .. })
                && err.to_string().contains("[5.000, 5.100]"),
            "{err}"
        );
        // The gap's ends are present, with the velocity of their own span.
        assert!((st.state_at(1, 5.0).unwrap().velocity[0] - 10.0).abs() < 1e-9);
        assert_eq!(st.objects_at(2.0).len(), 0);
        assert!(matches!(st.state_at(2, 0.0), Err(TrajectoryError::UnknownObject(2))));
    }
}
