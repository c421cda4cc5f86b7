# Traffic density x the ego's sensor preset on the default scenario, oracle-observed boxes:
# `tacood sweep scenarios/sweeps/density-sensor.yaml --out out/sweep-density --jobs 2`.
base: ../intersection.yaml
set: {duration: 25, perception.model: oracle-observed}
grid:
  traffic.demand.period: [3.0, 1.5, 0.75]     # seconds between background departures
  agents.0.sensor: [vlp-16, hdl-32e, hdl-64e, os-128]
seeds: [1, 2]
plots:
  - {metric: AP@0.5, x: traffic.demand.period, group: agents.0.sensor}
  - {metric: num_gt, x: traffic.demand.period}
