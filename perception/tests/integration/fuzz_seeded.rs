//! The detections reader's fuzz harness (`perception::eval::detections::fuzz`), run briefly on
//! seeded mutations of `fuzz/seeds/detections_jsonl/` (the long run is cargo-fuzz's).

#[test]
fn detections_jsonl() {
    let dir = crate::support::repo("fuzz/seeds/detections_jsonl");
    let mut files: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    let seeds: Vec<Vec<u8>> = files.iter().map(|f| std::fs::read(f).unwrap()).collect();
    assert!(!seeds.is_empty());
    sim::fuzzing::seeded_run(perception::eval::detections::fuzz, &seeds, 3000, 6);
}
