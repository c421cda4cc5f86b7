//! `tacood test`: the shipped suite's fast cases pass, a failed expectation exits 1 naming the
//! measured value (also in JUnit XML), an invalid suite exits 2 before anything runs.

use std::path::Path;
use std::process::{Command, Output};

fn tacood(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tacood")).args(args).output().unwrap()
}

#[test]
fn the_shipped_suite_passes_and_a_failed_expectation_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    let suite = repo.join("scenarios/suites/small-intersections.yaml");
    let out = dir.path().join("out");
    let junit = dir.path().join("junit.xml");
    let fast =
        "intersection-aligned,t-junction-observed,t-junction-brake-acc,t-junction-brake-blind";
    let o = tacood(&[
        "test",
        suite.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--jobs",
        "2",
        "--only",
        fast,
        "--junit",
        junit.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("4 cases passed") && !stdout.contains("FAIL"), "{stdout}");
    let x = std::fs::read_to_string(&junit).unwrap();
    assert!(x.contains("tests=\"4\" failures=\"0\""), "{x}");

    // An expectation the run cannot meet: exit 1, the measured value named, JUnit failure.
    let failing = dir.path().join("failing.yaml");
    std::fs::write(
        &failing,
        format!(
            "cases:\n  - name: too-much\n    scenario: {}\n    set: {{warmup: 8, duration: 10}}\n    expect: [\"AP@0.7 >= 101\", \"safety.collisions == 0\"]\n",
            repo.join("scenarios/t-junction.yaml").display()
        ),
    )
    .unwrap();
    let o = tacood(&[
        "test",
        failing.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--junit",
        junit.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("| too-much | ok | AP@0.7 >= 101 | 100.0 | FAIL |"), "{stdout}");
    assert!(stdout.contains("| too-much | ok | safety.collisions == 0 | 0 | pass |"), "{stdout}");
    let x = std::fs::read_to_string(&junit).unwrap();
    // Read as a JUnit consumer reads it: an XML document, testsuite > testcase > failure.
    let doc = roxmltree::Document::parse(&x).unwrap_or_else(|e| panic!("not XML ({e}): {x}"));
    let suite = doc.root_element();
    assert_eq!(suite.tag_name().name(), "testsuite");
    assert_eq!((suite.attribute("tests"), suite.attribute("failures")), (Some("1"), Some("1")));
    let case = suite.children().find(|n| n.has_tag_name("testcase")).unwrap();
    assert_eq!(case.attribute("name"), Some("too-much"));
    let failures: Vec<_> = case.children().filter(|n| n.has_tag_name("failure")).collect();
    assert_eq!(failures.len(), 1, "{x}");
    assert_eq!(failures[0].attribute("message"), Some("AP@0.7 >= 101 (measured 100.0)"));

    // An invalid suite: exit 2, nothing run.
    std::fs::write(
        &failing,
        "cases:\n  - name: bad\n    scenario: nowhere.yaml\n    expect: [\"AP@0.7 >= 1\"]\n",
    )
    .unwrap();
    let fresh = dir.path().join("never");
    let o = tacood(&["test", failing.to_str().unwrap(), "--out", fresh.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("cases[0] (bad)"));
    assert!(!fresh.exists());
}
