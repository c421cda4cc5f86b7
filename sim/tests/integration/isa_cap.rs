//! `TACOOD_ISA` caps the instruction set for the whole process, and every build of the caster
//! writes the same dataset bytes: this test re-runs its own binary once per narrower variant
//! (the cap is read once per process) and compares what each child wrote with its own.

use crate::support::*;
use sim::isa::{Isa, CAP_VAR};
use std::path::Path;
use std::process::Command;

/// Where a child writes; unset in the parent.
const CHILD_OUT: &str = "TACOOD_TEST_ISA_CHILD_OUT";

fn write_dataset(out: &Path) {
    let sc = busy_scenario(out, &[]);
    let store = store_of(&busy_objects(), 10.0);
    sim::dataset::write(&sc, &store, &world_with_mesh(), &out.join("d"), &dataset_opts()).unwrap();
    std::fs::write(out.join("isa.txt"), Isa::best().name()).unwrap();
}

/// The child's half: a no-op unless the parent started this process.
#[test]
fn child_writes_a_dataset_under_the_cap() {
    if let Some(out) = std::env::var_os(CHILD_OUT) {
        write_dataset(Path::new(&out));
    }
}

#[test]
fn every_capped_build_writes_the_same_dataset() {
    if std::env::var_os(CHILD_OUT).is_some() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let mine = tmp.path().join("best");
    std::fs::create_dir_all(&mine).unwrap();
    write_dataset(&mine);
    let want = files(&mine.join("d"));
    assert!(want.len() > 10, "{} files", want.len());
    let isas = sim::isa::variants_for_test("isa_cap::every_capped_build_writes_the_same_dataset");
    for &isa in isas.iter().filter(|&&i| i != Isa::best()) {
        let out = tmp.path().join(isa.name());
        std::fs::create_dir_all(&out).unwrap();
        let run = Command::new(std::env::current_exe().unwrap())
            .args(["--exact", "isa_cap::child_writes_a_dataset_under_the_cap", "--test-threads=1"])
            .env(CAP_VAR, isa.name())
            .env(CHILD_OUT, &out)
            .output()
            .unwrap();
        assert!(run.status.success(), "{isa:?}: {}", String::from_utf8_lossy(&run.stdout));
        assert_eq!(std::fs::read_to_string(out.join("isa.txt")).unwrap(), isa.name());
        let got = files(&out.join("d"));
        assert_eq!(got.len(), want.len(), "{isa:?}");
        for ((pa, a), (pb, b)) in got.iter().zip(&want) {
            assert_eq!(pa, pb);
            // scenario.yaml holds the output's own absolute paths.
            if !pa.ends_with("scenario.yaml") {
                assert!(a == b, "{isa:?}: {pa} differs from the {:?} build's", Isa::best());
            }
        }
    }
}
