# Single-lane roundabout (radius 20 m) with four arms.
name: roundabout
seed: 23
duration: 60.0
warmup: 5.0
traffic:
  engine: sumo
  net: roundabout/roundabout.net.xml
  additional: [common/vtypes.add.xml]
  routes: [roundabout/cavs.rou.xml]
  demand: {period: 2.0, fringe_factor: 10, vtype: mix}
  step_length: 0.05
agents:
  - {id: cav1, kind: cav, vehicle: cav1, sensor: hdl-64e, mount: [0.0, 0.0, 1.8, 0, 0, 0]}
  - {id: cav2, kind: cav, vehicle: cav2, sensor: hdl-32e, mount: [0.0, 0.0, 1.8, 0, 0, 0]}
  - {id: rsu1, kind: rsu, position: [0.0, 0.0, 0.0], sensor: hdl-64e, mount: [0, 0, 5.0, 0, 0, 0]}
output:
  dir: out/roundabout
