//! The closed loop closes: with `control.ego: acc` the ego drives on its own detections behind
//! a lead that brakes hard to a standstill on the T-junction's main road.

use std::path::Path;
use std::process::Command;

/// A scenario folder: the lead departs at 0 s, the ego 3 s behind it; the lead brakes to a
/// stop over 2 s at t = 12 s and stays there.
fn scenario(dir: &Path) -> std::path::PathBuf {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    std::fs::write(
        dir.join("lead.rou.xml"),
        r#"<routes>
    <vehicle id="lead" type="car" depart="0.00" departSpeed="max"><route edges="W2J J2E"/></vehicle>
    <vehicle id="cav1" type="cav" depart="3.00" departSpeed="max"><route edges="W2J J2E"/></vehicle>
</routes>
"#,
    )
    .unwrap();
    let yaml = format!(
        "name: acc-brake\nseed: 3\nduration: 20.0\nwarmup: 4.0\ntraffic:\n  engine: sumo\n  net: {}\n  additional: [{}]\n  routes: [lead.rou.xml]\n  step_length: 0.05\nagents:\n  - {{id: cav1, kind: cav, vehicle: cav1, sensor: hdl-32e, mount: [0.0, 0.0, 1.8, 0, 0, 0]}}\ncontrol:\n  ego: acc\n  scripted: [{{vehicle: lead, at: 12.0, speed: 0.0, duration: 2.0}}]\n",
        repo.join("t-junction/t-junction.net.xml").display(),
        repo.join("common/vtypes.add.xml").display()
    );
    let path = dir.join("acc.yaml");
    std::fs::write(&path, yaml).unwrap();
    path
}

fn run(sc: &Path, out: &Path, model: &str) -> serde_json::Value {
    let o = Command::new(env!("CARGO_BIN_EXE_tacood"))
        .args(["run", sc.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"])
        .args(["--set", &format!("perception.model={model}")])
        .output()
        .unwrap();
    assert!(o.status.success(), "{model}: {}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap()
}

/// (speed, commanded) per row of loop.csv.
fn speeds(out: &Path) -> Vec<(f64, Option<f64>)> {
    let csv = std::fs::read_to_string(out.join("loop.csv")).unwrap();
    csv.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[1].parse().unwrap(), f[3].parse().ok())
        })
        .collect()
}

#[test]
fn acc_stops_behind_a_braking_lead_and_a_blind_ego_hits_it() {
    let dir = tempfile::tempdir().unwrap();
    let sc = scenario(dir.path());
    let seeing = dir.path().join("seeing");
    let m = run(&sc, &seeing, "oracle-aligned");
    let s = &m["safety"];
    assert_eq!(m["control"], "acc");
    assert_eq!(s["collisions"], 0, "{s}");
    assert_eq!(s["sumo_collisions"], 0, "{s}");
    assert!(s["min_ttc"].as_f64().unwrap() > 1.0, "{s}");
    // The ego really stopped behind the lead (it was not simply slower all along).
    let rows = speeds(&seeing);
    assert!(rows.iter().any(|r| r.0 > 12.0), "the ego never cruised");
    assert!(rows.last().unwrap().0 < 1.5, "the ego did not slow to a crawl: {:?}", rows.last());
    // Speed mode 32: the speed commanded at one step is the speed SUMO reports at the next.
    let pairs: Vec<(f64, f64)> = rows.windows(2).filter_map(|w| Some((w[0].1?, w[1].0))).collect();
    assert!(pairs.len() > 200, "{}", pairs.len());
    for (commanded, next) in pairs {
        assert!((commanded - next).abs() < 1e-6, "commanded {commanded}, SUMO drove {next}");
    }
    // The same run with perception blinded: the controller acts on detections, so it drives on.
    let blind = dir.path().join("blind");
    let m = run(&sc, &blind, "none");
    let s = &m["safety"];
    assert!(s["collisions"].as_u64().unwrap() >= 1, "the blind ego did not collide: {s}");
    assert!(s["sumo_collisions"].as_u64().unwrap() >= 1, "SUMO saw no collision: {s}");
    assert_eq!(s["min_ttc"], 0.0);
    assert!(blind.join("loop.png").is_file() && seeing.join("loop.csv").is_file());
}
