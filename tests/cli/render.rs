//! `tacood render` on a dataset written by the library: PNGs per agent and fused, detections
//! drawn above the score threshold only, unknown frames refused.

use crate::support::*;
use sim::dataset;
use std::path::Path;

/// `tacood render` on a dataset on disk: one PNG per agent and a fused one for each frame
/// asked for, detections drawn in red only where given (and above the score threshold), and
/// an unknown frame refused naming the file and the frames there are.
#[test]
fn render_draws_saved_frames_and_detections() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = busy_scenario(tmp.path(), &[]);
    let s = dataset::write(
        &sc,
        &store_of(&busy_objects(), 10.0),
        &busy_world(),
        &tmp.path().join("d"),
        &dataset_opts(),
    )
    .unwrap();
    let recs = sim::export::read_frames(&s.dir).unwrap();
    let f = &recs[recs.len() / 2];
    let render = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_tacood"))
            .arg("render")
            .arg(&s.dir)
            .args(args)
            .output()
            .unwrap()
    };
    let red = |png: &Path| {
        image::open(png).unwrap().to_rgb8().pixels().filter(|p| p.0 == [255, 40, 40]).count()
    };

    let plain = tmp.path().join("plain");
    let run = render(&[
        "--frames",
        &format!("{},{}", recs[0].frame, f.frame),
        "--out",
        plain.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    for r in [&recs[0], f] {
        for name in f.agents.iter().map(|a| a.id.as_str()).chain(["fused"]) {
            assert!(
                plain.join(format!("{:06}_{name}.png", r.frame)).is_file(),
                "frame {} {name}",
                r.frame
            );
        }
    }
    assert_eq!(red(&plain.join(format!("{:06}_fused.png", f.frame))), 0);

    // A 4 m detection 6 m ahead of the ego, scored above and below the threshold.
    let dets = tmp.path().join("dets.jsonl");
    std::fs::write(&dets, format!("{{\"frame\":{},\"boxes\":[[6,0,0,4,2,1.5,0],[-6,0,0,4,2,1.5,0]],\"scores\":[0.9,0.3]}}\n", f.frame)).unwrap();
    let drawn = tmp.path().join("drawn");
    let run = render(&[
        "--frames",
        &f.frame.to_string(),
        "--detections",
        dets.to_str().unwrap(),
        "--out",
        drawn.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let n = red(&drawn.join(format!("{:06}_fused.png", f.frame)));
    // One box outline at 0.1 m a pixel: about 2 * (40 + 20) pixels; the low-scoring one not drawn.
    assert!((80..=200).contains(&n), "{n} red pixels");

    let run = render(&["--frames", "99999"]);
    assert_eq!(run.status.code(), Some(2));
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("frame 99999") && err.contains("frames.jsonl"), "{err}");
}
