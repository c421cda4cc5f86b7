//! One revolution's points, as a real sensor delivers them.

use crate::trajectory::ObjectId;
use std::collections::BTreeMap;

/// One return: position in the sensor frame at its own firing time, absolute time `t`,
/// channel `ring` and the id of the object hit (0 = static geometry).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct Point {
    pub xyz: [f32; 3],
    pub intensity: f32,
    pub t: f64,
    pub ring: u16,
    pub object: ObjectId,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Scan {
    pub agent: String,
    pub revolution: i64,
    pub scan_start: f64,
    pub scan_end: f64,
    /// In firing order: by column, then ring.
    pub points: Vec<Point>,
}

/// How many points hit an object and their mean firing time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    pub num_points: usize,
    pub mean_time: f64,
}

/// Per object hit: number of points and their mean time (the observation time).
pub fn observations(points: &[Point]) -> BTreeMap<ObjectId, Observation> {
    // Ids are dense (1, 2, ... in order of appearance): a table indexed by id, summed in point
    // order as before (the same bits), without a map lookup per point.
    let mut acc: Vec<(usize, f64)> = Vec::new();
    for p in points.iter().filter(|p| p.object != 0) {
        let i = p.object as usize;
        if i >= acc.len() {
            acc.resize(i + 1, (0, 0.0));
        }
        let e = &mut acc[i];
        e.0 += 1;
        e.1 += p.t;
    }
    acc.into_iter()
        .enumerate()
        .filter(|(_, (n, _))| *n > 0)
        .map(|(id, (n, s))| {
            (id as ObjectId, Observation { num_points: n, mean_time: s / n as f64 })
        })
        .collect()
}
