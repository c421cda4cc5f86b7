# highway-env's merge-v0: a two-lane highway at about 30 m/s that a car from an on-ramp (v4)
# merges into, ending at an obstacle at the end of the ramp's merging lane. The ego on the loop's
# ACC, the merging car as a CAV, and a roadside unit beside the merging lane.
name: merge
seed: 15
duration: 12.0
warmup: 2.0
traffic:
  engine: highway-env
  env: merge-v0
  step_length: 0.05
agents:
  - {id: ego, kind: cav, vehicle: ego, sensor: hdl-64e, mount: [0.0, 0.0, 1.8, 0, 0, 0]}
  - {id: cav1, kind: cav, vehicle: v4, sensor: hdl-32e, mount: [0.0, 0.0, 1.8, 0, 0, 0]}
  - {id: rsu1, kind: rsu, position: [270.0, -13.0, 0.0], sensor: hdl-32e, mount: [0, 0, 5.0, 0, 0, 1.571]}
world: {blocks: true}
communication: {latency: 0.0, range: 100.0}
control:
  ego: acc
  acc: {desired_speed: 30.0}
output:
  dir: out/merge
