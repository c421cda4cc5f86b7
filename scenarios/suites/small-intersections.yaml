# Regression suite of the three small junctions (short windows), the reference detectors, the
# shipped single-frame detector and the closed loop:
# `tacood test scenarios/suites/small-intersections.yaml --out out/suite --jobs 2 --junit out/suite.xml`.
# The project's own tests run the fast cases (`tests/cli/suite_cli.rs`).
cases:
  - name: intersection-aligned
    scenario: ../intersection.yaml
    set: {warmup: 15, duration: 18}
    expect: ["AP@0.7 == 100", "safety.collisions == 0", "realtime_factor >= 1"]
  - name: intersection-extrapolated
    scenario: ../intersection.yaml
    set: {warmup: 15, duration: 18, perception.model: oracle-extrapolated, communication.latency: 0.1}
    expect: ["AP@0.7 >= 90", "AP@0.5 >= 95"]
  - name: intersection-single-frame
    scenario: ../intersection.yaml
    set: {warmup: 15, duration: 20, perception.model: single-frame}
    expect: ["AP@0.5 >= 70", "AP@0.7 >= 15"]
  - name: t-junction-observed
    scenario: ../t-junction.yaml
    set: {warmup: 8, duration: 12, perception.model: oracle-observed}
    expect: ["AP@0.5 >= 90", "mean_center_error <= 1.0"]
  - name: roundabout-aligned
    scenario: ../roundabout.yaml
    set: {duration: 10}
    expect: ["AP@0.7 == 100"]
  - name: t-junction-brake-acc
    scenario: ../t-junction-brake.yaml
    expect: ["safety.collisions == 0", "safety.sumo_collisions == 0", "safety.min_ttc >= 1.0", "safety.progress >= 0.9"]
  - name: t-junction-brake-blind
    scenario: ../t-junction-brake.yaml
    set: {perception.model: none}
    expect: ["safety.collisions >= 1"]
