//! `trajectories.csv` (conventions.md): written from the trajectory store, and read back into one
//! (so a dataset's consumers pose sensors and objects at any time with THE interpolation rule).

use super::{atomic_write, ExportError};
use crate::trajectory::{ObjectClass, ObjectInfo, Sample, Track, TrajectoryStore};
use std::fmt::Write as _;
use std::path::Path;

/// Decimals `trajectories_csv` writes: times (whole milliseconds), box centres, yaw, box sizes,
/// speed.
const T_DECIMALS: usize = 3;
const XYZ_DECIMALS: usize = 4;
const YAW_DECIMALS: usize = 6;
const SIZE_DECIMALS: usize = 3;
const SPEED_DECIMALS: usize = 4;
/// The step length of a file whose objects have one row each.
const DEFAULT_STEP: f64 = 0.05;

/// `v` written with `decimals` and read back.
fn written(v: f64, decimals: usize) -> f64 {
    format!("{v:.decimals$}").parse().expect("a formatted finite number parses")
}

/// A time read from the file (seconds of at most 3 decimals) as the store holds it.
fn whole_ms(t: f64) -> f64 {
    (t * 1000.0).round() / 1000.0
}

/// `s` as `trajectories.csv` serves it: the row `trajectories_csv` writes, read back as
/// `parse_trajectories_csv` reads it.
pub fn sample_as_written(s: &Sample) -> Sample {
    Sample {
        t: whole_ms(written(s.t, T_DECIMALS)),
        x: written(s.x, XYZ_DECIMALS),
        y: written(s.y, XYZ_DECIMALS),
        z: written(s.z, XYZ_DECIMALS),
        yaw: written(s.yaw, YAW_DECIMALS),
        speed: written(s.speed, SPEED_DECIMALS),
    }
}

/// The trajectories as `trajectories.csv` serves them, kept up to a growing store: what
/// `read_trajectories_csv` of the file `trajectories_csv(store)` gives, without writing it.
/// Online consumers that must see what a dataset's reader sees (the loop's detectors posing
/// their points) read this rather than the recorder's store, whose values the file rounds.
#[derive(Debug, Clone)]
pub struct AsWritten {
    store: TrajectoryStore,
    /// The smallest sample interval so far (the reader's step length).
    min_step: f64,
}

impl Default for AsWritten {
    fn default() -> Self {
        let mut store = TrajectoryStore::new(DEFAULT_STEP);
        (store.t_start, store.t_end) = (f64::INFINITY, f64::NEG_INFINITY);
        AsWritten { store, min_step: f64::INFINITY }
    }
}

impl AsWritten {
    pub fn store(&self) -> &TrajectoryStore {
        &self.store
    }

    /// Takes in every track and sample of `store` beyond those already taken, as written.
    /// `store` must only have grown since the last call (the recorder appends), so calling this
    /// after each step keeps `self` equal to the file of the run so far.
    pub fn extend(&mut self, store: &TrajectoryStore) {
        let served = &mut self.store;
        for tr in &store.tracks {
            let slot = tr.info.id as usize - 1;
            let i = &tr.info;
            let info = ObjectInfo {
                id: i.id,
                name: i.id.to_string(),
                class: i.class,
                vclass: String::new(),
                type_id: String::new(),
                length: written(i.length, SIZE_DECIMALS),
                width: written(i.width, SIZE_DECIMALS),
                height: written(i.height, SIZE_DECIMALS),
            };
            if served.tracks.len() <= slot {
                served
                    .tracks
                    .resize_with(slot + 1, || Track { info: info.clone(), samples: Vec::new() });
            }
            let mine = &mut served.tracks[slot];
            mine.info = info;
            let from = mine.samples.len();
            for s in &tr.samples[from..] {
                let s = sample_as_written(s);
                if let Some(prev) = mine.samples.last() {
                    self.min_step = self.min_step.min(s.t - prev.t);
                }
                served.t_start = served.t_start.min(s.t);
                served.t_end = served.t_end.max(s.t);
                mine.samples.push(s);
            }
        }
        served.step_length = if self.min_step.is_finite() { self.min_step } else { DEFAULT_STEP };
    }
}

/// `trajectories.csv` as conventions.md defines it: `t,id,class,x,y,z,yaw,l,w,h,speed`,
/// one row per object per step, (x, y, z) the box centre, times in milliseconds; rows ordered by
/// time (as written), then id.
pub fn trajectories_csv(store: &TrajectoryStore) -> String {
    let mut rows: Vec<(f64, u32, usize)> = Vec::new();
    for tr in &store.tracks {
        for (i, s) in tr.samples.iter().enumerate() {
            // The written time: two times that round to one millisecond are ordered by id.
            let t = format!("{:.*}", T_DECIMALS, s.t).parse().unwrap_or(s.t);
            rows.push((t, tr.info.id, i));
        }
    }
    rows.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut out = String::from("t,id,class,x,y,z,yaw,l,w,h,speed\n");
    for (_, id, i) in rows {
        let tr = &store.tracks[id as usize - 1];
        let s = &tr.samples[i];
        let inf = &tr.info;
        writeln!(
            out,
            "{:.*},{},{},{:.*},{:.*},{:.*},{:.*},{:.*},{:.*},{:.*},{:.*}",
            T_DECIMALS,
            s.t,
            id,
            inf.class.as_str(),
            XYZ_DECIMALS,
            s.x,
            XYZ_DECIMALS,
            s.y,
            XYZ_DECIMALS,
            s.z,
            YAW_DECIMALS,
            s.yaw,
            SIZE_DECIMALS,
            inf.length,
            SIZE_DECIMALS,
            inf.width,
            SIZE_DECIMALS,
            inf.height,
            SPEED_DECIMALS,
            s.speed
        )
        .unwrap();
    }
    out
}

pub fn write_trajectories_csv(store: &TrajectoryStore, path: &Path) -> std::io::Result<()> {
    atomic_write(path, trajectories_csv(store).as_bytes())
}

const CLASSES: [ObjectClass; 6] = [
    ObjectClass::Car,
    ObjectClass::Truck,
    ObjectClass::Bus,
    ObjectClass::Motorcycle,
    ObjectClass::Bicycle,
    ObjectClass::Pedestrian,
];

/// A store rebuilt from `trajectories.csv`: one track per id (names are the ids, vClass and type
/// are not in the file), the step length the smallest time between two samples of one object.
pub fn read_trajectories_csv(path: &Path) -> Result<TrajectoryStore, ExportError> {
    let text = std::fs::read_to_string(path).map_err(|e| ExportError::io(path, e))?;
    parse_trajectories_csv(&text, path)
}

/// `read_trajectories_csv` of the file's text (`path` names it in errors).
pub fn parse_trajectories_csv(text: &str, path: &Path) -> Result<TrajectoryStore, ExportError> {
    let bad = |line: usize, message: String| ExportError::Format {
        path: path.to_path_buf(),
        message: format!("line {line}: {message}"),
    };
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, h)) if h.trim() == "t,id,class,x,y,z,yaw,l,w,h,speed" => {}
        _ => return Err(bad(1, "expected the header t,id,class,x,y,z,yaw,l,w,h,speed".into())),
    }
    // Ids are contiguous from 1, each with a row: none exceeds the row count (a larger one would
    // only allocate before failing).
    let rows = text.lines().count();
    let mut tracks: Vec<Option<Track>> = Vec::new();
    for (i, line) in lines.filter(|(_, l)| !l.trim().is_empty()) {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 11 {
            return Err(bad(i + 1, format!("expected 11 fields, found {}", f.len())));
        }
        let num = |k: usize, name: &str| {
            f[k].trim().parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| {
                bad(i + 1, format!("field `{name}`: expected a finite number, found `{}`", f[k]))
            })
        };
        let id: u32 =
            f[1].trim().parse().ok().filter(|&v| v > 0 && v as usize <= rows).ok_or_else(|| {
                bad(
                    i + 1,
                    format!(
                        "field `id`: expected a positive integer up to the row count ({rows}), \
                         found `{}`",
                        f[1]
                    ),
                )
            })?;
        let class = CLASSES
            .into_iter()
            .find(|c| c.as_str() == f[2].trim())
            .ok_or_else(|| bad(i + 1, format!("field `class`: expected one of car, truck, bus, motorcycle, bicycle, pedestrian, found `{}`", f[2])))?;
        // Times are whole milliseconds (what the writer keeps, SUMO's resolution): a finer
        // time would be written as another row's, or out of its object's order.
        let t = num(0, "t")?;
        let ms = (t * 1000.0).round();
        if !((0.0..=1e12).contains(&ms) && (t * 1000.0 - ms).abs() <= 1e-6) {
            return Err(bad(
                i + 1,
                format!(
                    "field `t`: expected seconds in whole milliseconds (at most 3 decimals) \
                     from 0 to 1e9, found `{}`",
                    f[0]
                ),
            ));
        }
        let sample = Sample {
            t: whole_ms(t),
            x: num(3, "x")?,
            y: num(4, "y")?,
            z: num(5, "z")?,
            yaw: num(6, "yaw")?,
            speed: num(10, "speed")?,
        };
        let slot = id as usize - 1;
        if tracks.len() <= slot {
            tracks.resize_with(slot + 1, || None);
        }
        let track = tracks[slot].get_or_insert_with(|| Track {
            info: ObjectInfo {
                id,
                name: id.to_string(),
                class,
                vclass: String::new(),
                type_id: String::new(),
                length: 0.0,
                width: 0.0,
                height: 0.0,
            },
            samples: Vec::new(),
        });
        (track.info.length, track.info.width, track.info.height) =
            (num(7, "l")?, num(8, "w")?, num(9, "h")?);
        if track.samples.last().is_some_and(|s| s.t >= sample.t) {
            return Err(bad(
                i + 1,
                format!("object {id}: time {} does not follow its previous row", sample.t),
            ));
        }
        track.samples.push(sample);
    }
    let tracks: Vec<Track> = tracks
        .into_iter()
        .enumerate()
        .map(|(i, t)| {
            t.ok_or_else(|| {
                bad(0, format!("object ids are not contiguous: id {} has no rows", i + 1))
            })
        })
        .collect::<Result<_, _>>()?;
    let step = tracks
        .iter()
        .flat_map(|t| t.samples.windows(2).map(|w| w[1].t - w[0].t))
        .fold(f64::INFINITY, f64::min);
    let mut store = TrajectoryStore::new(if step.is_finite() { step } else { DEFAULT_STEP });
    store.t_start =
        tracks.iter().filter_map(|t| t.samples.first()).map(|s| s.t).fold(f64::INFINITY, f64::min);
    store.t_end = tracks
        .iter()
        .filter_map(|t| t.samples.last())
        .map(|s| s.t)
        .fold(f64::NEG_INFINITY, f64::max);
    store.tracks = tracks;
    Ok(store)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::Sample;

    /// Found by the `trajectories_csv` fuzz target (fuzz/artifacts, 2026-12-17): a time finer
    /// than a millisecond was written as another row's, out of the rows' order, so the file did
    /// not read back the same; such times are now an error, and rows sharing a written time are
    /// ordered by id.
    #[test]
    fn times_finer_than_a_millisecond_are_errors() {
        let head = "t,id,class,x,y,z,yaw,l,w,h,speed\n";
        let row = |t: &str, id: u32| format!("{t},{id},car,1,2,0.75,0,4.6,1.85,1.5,13\n");
        let p = Path::new("trajectories.csv");
        for t in [".04950", "0.0504", "-0.001", "1e300"] {
            let text = format!("{head}{}{}", row("0.050", 1), row(t, 2));
            let err = parse_trajectories_csv(&text, p).unwrap_err().to_string();
            assert!(err.contains("line 3") && err.contains("whole milliseconds"), "{t}: {err}");
        }
        // The fuzzer's input, reduced: ids 1 and 2 at 0.050 (one written as 0.0500).
        let text = format!("{head}{}{}", row("0.0500", 2), row("0.050", 1));
        let store = parse_trajectories_csv(&text, p).unwrap();
        let once = trajectories_csv(&store);
        assert!(once.lines().nth(1).unwrap().starts_with("0.050,1,"), "{once}");
        let again = trajectories_csv(&parse_trajectories_csv(&once, p).unwrap());
        assert_eq!(again, once);
        // Rows a store holds at times that round to one millisecond are written by id.
        let mut store = TrajectoryStore::new(0.05);
        let info = |id| ObjectInfo {
            id,
            name: String::new(),
            class: ObjectClass::Car,
            vclass: String::new(),
            type_id: String::new(),
            length: 4.6,
            width: 1.85,
            height: 1.5,
        };
        for (t, name) in [(0.0501, "a"), (0.0499, "b")] {
            let s = Sample { t, x: 1.0, y: 2.0, z: 0.75, yaw: 0.0, speed: 13.0 };
            store.record(t, info, name, s);
        }
        let text = trajectories_csv(&store);
        let ids: Vec<&str> = text.lines().skip(1).map(|l| l.split(',').nth(1).unwrap()).collect();
        assert_eq!(ids, ["1", "2"], "{text}");
    }

    /// `AsWritten`, extended step by step, holds bit for bit what the file of the store so far
    /// reads back as (values the file rounds: a centre `front - l/2` 1e-14 off its 4 decimals,
    /// times accumulated in steps of 0.05 s, sizes of more than 3 decimals).
    #[test]
    fn as_written_equals_the_file_read_back() {
        let mut store = TrajectoryStore::new(0.05);
        let mut served = AsWritten::default();
        let info = |id| ObjectInfo {
            id,
            name: format!("veh{id}"),
            class: ObjectClass::Car,
            vclass: "passenger".into(),
            type_id: "car".into(),
            length: 4.6,
            width: 1.854_321,
            height: 1.5,
        };
        let mut t = 0.0;
        for k in 0..30 {
            t += 0.05;
            let x = -11.401 - 4.6 / 2.0;
            store.record(
                t,
                info,
                "a",
                Sample { t, x, y: 0.123_456_78 * t, z: 0.75, yaw: 0.3 * t, speed: 0.0 },
            );
            if k >= 10 && k != 20 {
                let s = Sample { t, x: 3.0 * t, y: -7.123_456_7, z: 0.9, yaw: -3.1, speed: 7.7 };
                store.record(t, info, "b", s);
            }
            served.extend(&store);
            if k % 7 == 3 || k == 29 {
                let text = trajectories_csv(&store);
                let back = parse_trajectories_csv(&text, Path::new("t.csv")).unwrap();
                let got = served.store();
                assert_eq!(got.step_length.to_bits(), back.step_length.to_bits(), "step {k}");
                assert_eq!((got.t_start, got.t_end), (back.t_start, back.t_end), "step {k}");
                assert_eq!(got.tracks.len(), back.tracks.len());
                for (a, b) in got.tracks.iter().zip(&back.tracks) {
                    assert_eq!(a.info, b.info);
                    assert_eq!(a.samples, b.samples, "step {k}");
                }
            }
        }
        // The recorder's values are not the file's: that is what `AsWritten` is for.
        assert_ne!(store.tracks[0].samples[3], served.store().tracks[0].samples[3]);
    }

    #[test]
    fn csv_round_trip_keeps_states_and_gaps() {
        let mut store = TrajectoryStore::new(0.05);
        let info = |class| {
            move |id| ObjectInfo {
                id,
                name: String::new(),
                class,
                vclass: "passenger".into(),
                type_id: "car".into(),
                length: 4.5,
                width: 1.8,
                height: 1.5,
            }
        };
        for k in 0..40 {
            let t = k as f64 * 0.05;
            store.record(
                t,
                info(ObjectClass::Car),
                "a",
                Sample { t, x: 10.0 * t, y: 1.0, z: 0.75, yaw: 3.1 + 0.1 * t, speed: 10.0 },
            );
            // "b" teleports: absent between 0.5 and 1.5 s.
            if !(0.5..1.5).contains(&t) {
                store.record(
                    t,
                    info(ObjectClass::Pedestrian),
                    "b",
                    Sample { t, x: -3.0, y: t, z: 0.9, yaw: 1.57, speed: 1.0 },
                );
            }
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("trajectories.csv");
        write_trajectories_csv(&store, &path).unwrap();
        let back = read_trajectories_csv(&path).unwrap();
        assert!((back.step_length - 0.05).abs() < 1e-9);
        assert_eq!(back.tracks.len(), 2);
        assert_eq!(back.tracks[1].info.class, ObjectClass::Pedestrian);
        for t in [0.0, 0.33, 0.44, 1.6, 1.93] {
            for id in [1, 2] {
                let (a, b) =
                    (store.state_at(id, t).unwrap().bbox, back.state_at(id, t).unwrap().bbox);
                assert!(
                    (a.x - b.x).abs() < 1e-4
                        && (a.y - b.y).abs() < 1e-4
                        && (a.yaw - b.yaw).abs() < 1e-6,
                    "id {id} t {t}"
                );
                assert_eq!((a.l, a.w, a.h), (b.l, b.w, b.h));
            }
        }
        assert!(back.state_at(2, 1.0).is_err(), "the teleport gap stays a gap");
    }

    #[test]
    fn a_bad_row_names_the_file_line_and_field() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("trajectories.csv");
        std::fs::write(&path, "t,id,class,x,y,z,yaw,l,w,h,speed\n0.000,1,car,1.0,2.0,0.75,0.0,4.5,1.8,1.5,3.0\n0.050,1,tank,1.0,2.0,0.75,0.0,4.5,1.8,1.5,3.0\n").unwrap();
        let e = read_trajectories_csv(&path).unwrap_err().to_string();
        assert!(
            e.contains("trajectories.csv") && e.contains("line 3") && e.contains("class"),
            "{e}"
        );
    }

    /// Seen while writing its fuzz target: a huge id allocated a table of that many tracks (aborting the process),
    /// and non-finite numbers were taken as times and positions.
    #[test]
    fn huge_ids_and_non_finite_numbers_are_errors() {
        let head = "t,id,class,x,y,z,yaw,l,w,h,speed\n";
        let p = Path::new("trajectories.csv");
        let e = parse_trajectories_csv(&format!("{head}0,4000000000,car,1,2,0,0,4,2,1,3\n"), p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2") && e.contains("field `id`") && e.contains("(2)"), "{e}");
        for bad in ["NaN", "inf", "-inf"] {
            let e = parse_trajectories_csv(&format!("{head}{bad},1,car,1,2,0,0,4,2,1,3\n"), p)
                .unwrap_err()
                .to_string();
            assert!(e.contains("field `t`") && e.contains("finite"), "{bad}: {e}");
        }
    }
}
