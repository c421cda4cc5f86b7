# highway-env's highway-v0: three lanes, 20 vehicles at 20-25 m/s (IDM and MOBIL, 1.5 times
# highway-env's default density), simulated at
# 20 Hz. The ego (highway-env's controlled vehicle) follows its lane on the loop's ACC acting on
# its own detections, at up to 30 m/s; two vehicles ahead of it carry CAV sensors. At these
# speeds a 50 ms latency is 1.5 m of travel: where time alignment matters most.
name: highway
seed: 15
duration: 20.0
warmup: 2.0
traffic:
  engine: highway-env
  env: highway-v0
  config: {lanes_count: 3, vehicles_count: 20, vehicles_density: 1.5}
  step_length: 0.05
agents:
  - {id: ego, kind: cav, vehicle: ego, sensor: hdl-64e, mount: [0.0, 0.0, 1.8, 0, 0, 0]}
  - {id: cav1, kind: cav, vehicle: v1, sensor: hdl-32e, mount: [0.0, 0.0, 1.8, 0, 0, 0]}
  - {id: cav2, kind: cav, vehicle: v3, sensor: hdl-32e, mount: [0.0, 0.0, 1.8, 0, 0, 0]}
world: {blocks: true}
communication: {latency: 0.0, range: 100.0}
control:
  ego: acc
  acc: {desired_speed: 30.0}
output:
  dir: out/highway
