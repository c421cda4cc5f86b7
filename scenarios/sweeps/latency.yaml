# AP against communication latency for the reference detectors on the default scenario:
# `tacood sweep scenarios/sweeps/latency.yaml --out out/sweep-latency --jobs 2`.
base: ../intersection.yaml          # relative to this file
set: {duration: 25}                  # applied to every run
grid:
  communication.latency: [0.0, 0.1, 0.2]
  perception.model: [oracle-observed, oracle-extrapolated]
seeds: [1, 2, 3]
plots:
  - {metric: AP@0.7, x: communication.latency, group: perception.model}
