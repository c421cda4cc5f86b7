//! `tacood check` on broken scenarios: exit code 2 and a message naming file, line, column, field.

use std::path::Path;
use std::process::Command;

fn check(yaml: &str) -> (i32, String) {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("broken.yaml");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    std::fs::write(&file, yaml.replace("NET", root.to_str().unwrap())).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_tacood"))
        .arg("check")
        .arg(&file)
        .current_dir(dir.path())
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).replace(&file.display().to_string(), "FILE"),
    )
}

const GOOD: &str = "name: t\nseed: 1\nduration: 10\ntraffic:\n  engine: sumo\n  net: NET/t-junction/t-junction.net.xml\n";

#[test]
fn good_file_passes_and_its_resolved_form_loads_again() {
    let (code, err) = check(GOOD);
    assert_eq!(code, 0, "{err}");
    let dir = tempfile::tempdir().unwrap();
    let sc = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/roundabout.yaml");
    let out = Command::new(env!("CARGO_BIN_EXE_tacood"))
        .args([
            "check",
            sc.to_str().unwrap(),
            "--set",
            "seed=99",
            "--out",
            dir.path().to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let resolved = dir.path().join("scenario.yaml");
    let text = std::fs::read_to_string(&resolved).unwrap();
    assert!(
        text.contains("seed: 99") && text.contains("step_length: 0.05"),
        "defaults and overrides are filled: {text}"
    );
    // Paths were made absolute, so the resolved file is valid from its new folder.
    let again = Command::new(env!("CARGO_BIN_EXE_tacood"))
        .args(["check", resolved.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
}

#[test]
fn unknown_key_names_line_column_and_expected_fields() {
    let (code, err) = check(&format!("{GOOD}  step_lenght: 0.1\n"));
    assert_eq!(code, 2);
    assert!(err.contains("FILE:7:3"), "{err}");
    assert!(err.contains("unknown field `step_lenght`") && err.contains("step_length"), "{err}");
}

#[test]
fn broken_yaml_names_line_and_column() {
    // A syntax error (a flow mapping closed by `]`), not a type error: line 3, column 23.
    let (code, err) = check("name: t\nduration: 10\ntraffic: {engine: sumo]\n");
    assert_eq!(code, 2);
    assert!(err.contains("FILE:3:23:") && err.contains("flow mapping"), "{err}");
}

#[test]
fn wrong_type_names_field_and_expected_form() {
    let (code, err) = check(&GOOD.replace("duration: 10", "duration: soon"));
    assert_eq!(code, 2);
    assert!(err.contains("FILE:3:11") && err.contains("duration") && err.contains("f64"), "{err}");
}

#[test]
fn unknown_sensor_preset_lists_the_presets() {
    let y = format!("{GOOD}agents:\n  - {{id: a, kind: rsu, position: [0, 0, 0], sensor: hdl-65e, mount: [0, 0, 5, 0, 0, 0]}}\n");
    let (code, err) = check(&y);
    assert_eq!(code, 2);
    assert!(err.contains("FILE:8:") && err.contains("hdl-65e") && err.contains("hdl-64e"), "{err}");
}

#[test]
fn missing_network_names_the_field_and_path() {
    let (code, err) =
        check(&GOOD.replace("NET/t-junction/t-junction.net.xml", "nowhere/x.net.xml"));
    assert_eq!(code, 2);
    assert!(
        err.contains("traffic.net")
            && err.contains("nowhere/x.net.xml")
            && err.contains("not found"),
        "{err}"
    );
}

#[test]
fn bad_override_names_the_key() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/intersection.yaml");
    let out = Command::new(env!("CARGO_BIN_EXE_tacood"))
        .args(["check", dir.to_str().unwrap(), "--set", "traffic.step_length=fast"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(err.contains("traffic.step_length") && err.contains("f64"), "{err}");
    let ok = Command::new(env!("CARGO_BIN_EXE_tacood"))
        .args(["check", dir.to_str().unwrap(), "--set", "agents.1.sensor=vlp-16", "--print"])
        .output()
        .unwrap();
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    assert!(String::from_utf8_lossy(&ok.stdout).contains("vlp-16"));
}

#[test]
fn single_frame_without_its_weights_names_the_field_and_files() {
    let (code, err) = check(&format!(
        "{GOOD}perception: {{model: single-frame, weights: nowhere/model.safetensors}}\n"
    ));
    assert_eq!(code, 2);
    assert!(
        err.contains("perception.weights") && err.contains("nowhere/model.safetensors"),
        "{err}"
    );
}

/// Every value a run would trip over later is refused by `check` up front, exit 2, naming the
/// field and what is allowed (these passed `check` before and failed, or hung, or wrote nulls,
/// in `run`).
#[test]
fn bad_values_are_refused_before_anything_runs() {
    let rsu = |extra: &str| {
        format!(
            "{GOOD}agents:\n  - {{id: a, kind: rsu, position: [0, 0, 0], sensor: vlp-16, \
             mount: [0, 0, 5, 0, 0, 0]{extra}}}\n"
        )
    };
    let cases = [
        (
            rsu(", sensor_overrides: {azimuth_steps: 0}"),
            "agents[0].sensor_overrides.azimuth_steps",
            "1 to 65536",
        ),
        (rsu(", sensor_overrides: {azimuth_steps: 4000000000}"), "azimuth_steps", "got 4000000000"),
        (rsu(", sensor_overrides: {frequency: .nan}"), "sensor_overrides.frequency", "(0, 100]"),
        (
            rsu(", sensor_overrides: {frequency: 1000000}"),
            "sensor_overrides.frequency",
            "5 to 20 Hz",
        ),
        (rsu(", sensor_overrides: {dropout: 1.5}"), "sensor_overrides.dropout", "[0, 1]"),
        (
            rsu(", sensor_overrides: {elevations_deg: []}"),
            "sensor_overrides.elevations_deg",
            "angles",
        ),
        (
            rsu(", sensor_overrides: {min_range: 50, max_range: 10}"),
            "sensor_overrides.max_range",
            "min_range",
        ),
        (rsu(", phase: 0.5"), "agents[0].phase", "one revolution"),
        (rsu("").replace("mount: [0, 0, 5", "mount: [.inf, 0, 5"), "agents[0].mount", "finite"),
        (
            rsu("").replace("position: [0, 0, 0]", "position: [.nan, 0, 0]"),
            "agents[0].position",
            "finite",
        ),
        (GOOD.replace("duration: 10", "duration: 1e9"), "duration", "(0, 3600]"),
        (
            format!("{GOOD}perception: {{score_threshold: .nan}}\n"),
            "perception.score_threshold",
            "[0, 1]",
        ),
        (
            format!("{GOOD}perception: {{eval_range: [1, 0, 0, 0, 1, 1]}}\n"),
            "perception.eval_range",
            "min below",
        ),
        (format!("{GOOD}communication: {{range: -1}}\n"), "communication.range", ">= 0"),
        (
            format!("{GOOD}lidar: {{defaults: {{range_noise: -0.1}}}}\n") + &rsu("")[GOOD.len()..],
            "range_noise",
            "after lidar.defaults",
        ),
    ];
    for (yaml, field, expected) in cases {
        let (code, err) = check(&yaml);
        assert_eq!(code, 2, "{yaml}: {err}");
        assert!(err.contains(field) && err.contains(expected), "{field}: {err}");
        assert_eq!(err.matches("error").count(), 1, "printed once: {err}");
    }
}

#[test]
fn each_engine_takes_its_own_traffic_keys() {
    let hw = "name: h\nduration: 10\nwarmup: 1\ntraffic:\n  engine: highway-env\n  env: highway-v0\n  config: {lanes_count: 3}\n";
    let (code, err) = check(hw);
    assert_eq!(code, 0, "{err}");
    for (yaml, field, says) in [
        (hw.replace("  env: highway-v0\n", ""), "traffic.env", "environment id"),
        (
            hw.replace(
                "  env: highway-v0\n",
                "  env: highway-v0\n  net: NET/t-junction/t-junction.net.xml\n",
            ),
            "traffic.net",
            "SUMO key",
        ),
        (format!("{hw}  step_length: 0.03\n"), "traffic.step_length", "whole number of Hz"),
        (
            GOOD.replace("engine: sumo", "engine: sumo\n  env: merge-v0"),
            "traffic.env",
            "highway-env key",
        ),
        (GOOD.replace("  net: NET/t-junction/t-junction.net.xml\n", ""), "traffic.net", "needs"),
    ] {
        let (code, err) = check(&yaml);
        assert_eq!(code, 2, "{yaml}: {err}");
        assert!(err.contains("FILE") && err.contains(field) && err.contains(says), "{err}");
    }
}

/// `check` and `run` refuse a bad value alike: exit 2, the same message, printed once, before
/// anything runs (`run` refused these only after SUMO had run, or not at all).
#[test]
fn run_refuses_what_check_refuses_with_the_same_message() {
    let sc = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/t-junction.yaml");
    let out = tempfile::tempdir().unwrap();
    let cases = [
        ("duration=1e9", "duration", "(0, 3600]"),
        ("lidar.defaults.frequency=1e6", "sensor_overrides.frequency", "(0, 100]"),
        ("agents.0.sensor_overrides.azimuth_steps=0", "azimuth_steps", "1 to 65536"),
        ("agents.0.sensor_overrides.dropout=1.5", "dropout", "[0, 1]"),
        ("perception.score_threshold=.nan", "perception.score_threshold", "[0, 1]"),
        ("agents.2.position=[1e6,0,0]", "agents[2].position", "expected x in [-300, 300]"),
        ("agents.2.position=[10,400,0]", "agents[2].position", "y in [-300, 100]"),
        ("agents.0.vehicle=ghost", "agents[0].vehicle", "no vehicle `ghost`"),
    ];
    for (set, field, expected) in cases {
        let mut messages = Vec::new();
        for cmd in ["check", "run"] {
            let quiet: &[&str] = if cmd == "run" { &["--quiet"] } else { &[] };
            let o = Command::new(env!("CARGO_BIN_EXE_tacood"))
                .args([cmd, sc.to_str().unwrap(), "--set", set, "--out"])
                .arg(out.path())
                .args(quiet)
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&o.stderr).into_owned();
            assert_eq!(o.status.code(), Some(2), "{cmd} --set {set}: {err}");
            assert!(err.contains(field) && err.contains(expected), "{cmd} --set {set}: {err}");
            assert_eq!(err.matches("error").count(), 1, "printed once: {err}");
            messages.push(err);
        }
        assert_eq!(messages[0], messages[1], "check and run disagree on --set {set}");
    }
    assert!(std::fs::read_dir(out.path()).unwrap().next().is_none(), "run wrote before refusing");
}

/// A CAV whose vehicle the route files do not define is refused (naming the ids they define),
/// but one riding a demand vehicle (`<prefix><n>`) or a flow's (`<flow>.<n>`) is not.
#[test]
fn a_cav_rides_a_vehicle_the_routes_or_the_demand_define() {
    let dir = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    std::fs::write(
        dir.path().join("r.rou.xml"),
        "<routes><vehicle id=\"car1\" depart=\"0\"><route edges=\"a\"/></vehicle>\
         <flow id=\"f\" begin=\"0\" end=\"9\" number=\"2\" from=\"a\" to=\"b\"/></routes>",
    )
    .unwrap();
    let yaml = |vehicle: &str| {
        format!(
            "{GOOD}  routes: [{}/r.rou.xml]\n  demand: {{prefix: bg}}\nagents:\n  - {{id: a, kind: cav, \
             vehicle: {vehicle}, sensor: vlp-16, mount: [0, 0, 2, 0, 0, 0]}}\n",
            dir.path().display()
        )
        .replace("NET", root.to_str().unwrap())
    };
    for ok in ["car1", "f.1", "bg12"] {
        let (code, err) = check(&yaml(ok));
        assert_eq!(code, 0, "{ok}: {err}");
    }
    for bad in ["car2", "f", "bgx", "bg"] {
        let (code, err) = check(&yaml(bad));
        assert_eq!(code, 2, "{bad}: {err}");
        assert!(
            err.contains("agents[0].vehicle")
                && err.contains(&format!("`{bad}`"))
                && err.contains("car1, f.<n>, bg<n>"),
            "{bad}: {err}"
        );
    }
}
