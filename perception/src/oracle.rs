//! Reference detectors that need no learning. They bound what any model can reach and measure
//! the TA-COOD problem itself: how much a detector loses when it ignores sub-frame time.
//!
//! - `oracle-aligned`: the aligned ground truth (sanity: 100 AP).
//! - `oracle-observed`: each object's box at its own observation time, the ego's where the ego
//!   saw it, else the cooperator's with the most points (as DairV2X/V2V4Real labels are fused).
//! - `oracle-extrapolated`: the same boxes moved to `t_aligned` with their true velocity at
//!   observation time: a perfect constant-velocity temporal model.
//! - `none`: no detections (a blind ego: the lower bound of a closed-loop study).

use crate::eval::FrameDetections;
use sim::frames::{FrameRecord, ObjectRecord, ObservedRecord};
use sim::geometry::Box3;
use sim::scenario::ModelKind;

/// Detections of a reference detector for one frame, in the ego frame at `t_aligned`, each box
/// labelled with its object's class.
///
/// # Panics
/// For `ModelKind::SingleFrame` and `StreamLts`, learned models (`detector::inference`,
/// `streamlts::online`), and
/// `ModelKind::External` (a user's program): not reference detectors.
pub fn detect(model: ModelKind, frame: &FrameRecord) -> FrameDetections {
    let (mut boxes, mut classes) = (Vec::new(), Vec::new());
    for o in frame.objects.iter().filter(|o| !o.is_ego) {
        let b = match model {
            ModelKind::OracleAligned => Some(o.box_aligned_ego),
            ModelKind::OracleObserved => {
                seen_by(frame, o).map(|ob| ob.bbox.in_frame(&frame.ego_pose_aligned))
            }
            ModelKind::OracleExtrapolated => seen_by(frame, o)
                .map(|ob| extrapolate(ob, frame.t_aligned).in_frame(&frame.ego_pose_aligned)),
            ModelKind::None => None,
            ModelKind::External => panic!("an external detector is not a reference detector"),
            ModelKind::SingleFrame | ModelKind::StreamLts => {
                panic!("a learned model is not a reference detector")
            }
        };
        if let Some(b) = b {
            boxes.push(b);
            classes.push(o.class);
        }
    }
    let scores = vec![1.0; boxes.len()];
    FrameDetections { frame: frame.frame, boxes, scores, classes }
}

/// The observation the fused label takes: the ego's if it hit the object, else the cooperator
/// with the most points (earlier agents win ties); None if no agent hit it.
fn seen_by<'a>(frame: &FrameRecord, o: &'a ObjectRecord) -> Option<&'a ObservedRecord> {
    let hit = o.observed.iter().filter(|ob| ob.num_points > 0);
    if let Some(ego) = hit.clone().find(|ob| ob.agent == frame.ego) {
        return Some(ego);
    }
    hit.fold(None, |best: Option<&ObservedRecord>, ob| match best {
        Some(b) if b.num_points >= ob.num_points => Some(b),
        _ => Some(ob),
    })
}

fn extrapolate(ob: &ObservedRecord, t: f64) -> Box3 {
    let dt = t - ob.time;
    Box3 { x: ob.bbox.x + ob.velocity[0] * dt, y: ob.bbox.y + ob.velocity[1] * dt, ..ob.bbox }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim::geometry::Pose;
    use sim::scenario::Aligned;
    use sim::trajectory::ObjectClass;

    fn observed(agent: &str, x: f64, time: f64, n: usize) -> ObservedRecord {
        let b = Box3 { x, y: 0.0, z: 0.75, l: 4.0, w: 2.0, h: 1.5, yaw: 0.0 };
        ObservedRecord {
            agent: agent.into(),
            bbox: b,
            box_sensor: b,
            time,
            velocity: [10.0, 0.0],
            num_points: n,
        }
    }

    /// One object moving at 10 m/s along x, at x = 10 at t_aligned = 1.0; the ego sensor sits
    /// at the origin rotated by 90 degrees, so ego-frame x = world y and ego-frame y = -world x.
    fn frame(obs: Vec<ObservedRecord>) -> FrameRecord {
        let pose = Pose { yaw: std::f64::consts::FRAC_PI_2, ..Default::default() };
        let aligned = Box3 { x: 10.0, y: 0.0, z: 0.75, l: 4.0, w: 2.0, h: 1.5, yaw: 0.0 };
        FrameRecord {
            frame: 3,
            t_aligned: 1.0,
            aligned: Aligned::ScanEnd,
            ego: "ego".into(),
            ego_pose_aligned: pose,
            agents: vec![],
            objects: vec![ObjectRecord {
                id: 2,
                name: "v".into(),
                class: ObjectClass::Car,
                is_ego: false,
                box_aligned: aligned,
                box_aligned_ego: aligned.in_frame(&pose),
                velocity: [10.0, 0.0],
                velocity_ego: [0.0, -10.0],
                observed: obs,
            }],
        }
    }

    #[test]
    fn observed_prefers_the_ego_and_extrapolation_recovers_the_aligned_box() {
        // The cooperator saw it at t=0.95 (x=9.5) with more points, the ego at t=0.92 (x=9.2).
        let f = frame(vec![observed("coop", 9.5, 0.95, 50), observed("ego", 9.2, 0.92, 10)]);
        let obs = detect(ModelKind::OracleObserved, &f);
        assert!((obs.boxes[0].y + 9.2).abs() < 1e-9, "{:?}", obs.boxes[0]);
        let ext = detect(ModelKind::OracleExtrapolated, &f);
        let want = f.objects[0].box_aligned_ego;
        assert!(
            (ext.boxes[0].x - want.x).abs() < 1e-9 && (ext.boxes[0].y - want.y).abs() < 1e-9,
            "{:?} vs {want:?}",
            ext.boxes[0]
        );
        let al = detect(ModelKind::OracleAligned, &f);
        assert_eq!(al.boxes[0], want);
    }

    #[test]
    fn unseen_objects_are_missed_and_most_points_wins_among_cooperators() {
        let f = frame(vec![observed("a", 9.0, 0.9, 0)]);
        assert!(detect(ModelKind::OracleObserved, &f).boxes.is_empty());
        assert_eq!(detect(ModelKind::OracleAligned, &f).boxes.len(), 1);
        let f = frame(vec![observed("a", 9.0, 0.9, 5), observed("b", 9.6, 0.96, 40)]);
        assert!((detect(ModelKind::OracleObserved, &f).boxes[0].y + 9.6).abs() < 1e-9);
    }
}
