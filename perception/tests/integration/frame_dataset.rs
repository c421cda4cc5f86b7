//! The local detector's samples: every agent's revolution once, each in its own sensor frame at
//! its scan end, with the vehicles it observed. A box drawn in the wrong frame (another agent's,
//! or the world) would hold none of the points that hit it.

use crate::support::*;
use perception::train::dataset::{Agents, EgoMotion, FrameDataset};

#[test]
fn every_agent_revolution_is_a_sample_in_its_own_frame() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = busy_scenario(tmp.path(), &[]);
    let store = store_of(&busy_objects(), 10.0);
    let out = tmp.path().join("d");
    let dir = sim::dataset::write(&sc, &store, &busy_world(), &out, &dataset_opts()).unwrap().dir;
    let records = sim::export::read_frames(&dir).unwrap();
    let open = |a: Agents| FrameDataset::open(std::slice::from_ref(&dir), EgoMotion::Compensate, a);
    let (ego, all) = (open(Agents::Ego).unwrap(), open(Agents::All).unwrap());
    assert_eq!(ego.len(), records.len());
    let revolutions: std::collections::HashSet<(String, i64)> = records
        .iter()
        .flat_map(|r| r.agents.iter().map(|a| (a.id.clone(), a.revolution)))
        .collect();
    assert_eq!(all.len(), revolutions.len());
    assert!(all.len() > ego.len() + records.len(), "{} samples", all.len());

    let (mut boxes, mut held) = (0, 0);
    for i in 0..all.len() {
        let s = all.load(i).unwrap();
        for b in &s.observed {
            let bb = b.bbox;
            let (sn, cs) = bb.yaw.sin_cos();
            let inside = s.points.iter().any(|p| {
                let (dx, dy) = (p[0] as f64 - bb.x, p[1] as f64 - bb.y);
                (cs * dx + sn * dy).abs() <= bb.l / 2.0 + 0.3
                    && (-sn * dx + cs * dy).abs() <= bb.w / 2.0 + 0.3
                    && (p[2] as f64 - bb.z).abs() <= bb.h / 2.0 + 0.3
            });
            boxes += 1;
            held += inside as usize;
        }
        // In the agent's own frame the ground lies its sensor's height below the origin (an RSU
        // on its pole: 5 m; in another agent's frame it would not).
        let height = all.agent(i).sensor_pose_end.z;
        let mut z: Vec<f32> = s.points.iter().map(|p| p[2]).collect();
        z.sort_by(f32::total_cmp);
        let ground = z[z.len() / 20] as f64;
        assert!((ground + height).abs() < 0.1, "sample {i}: ground at {ground}, sensor {height}");
        // Vehicles only: the busy scene's pedestrians are never targets.
        assert!(s.observed.iter().all(|b| b.bbox.l > 1.0), "sample {i}: a pedestrian target");
    }
    assert!(boxes > 50, "{boxes} observed boxes");
    assert_eq!(held, boxes, "observed boxes holding none of their points");
}
