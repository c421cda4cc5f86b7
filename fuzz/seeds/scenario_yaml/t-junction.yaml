# T-junction: a priority main road (west-east) and a yielding side road from the south.
name: t-junction
seed: 11
duration: 60.0
warmup: 5.0
traffic:
  engine: sumo
  net: t-junction/t-junction.net.xml
  additional: [common/vtypes.add.xml]
  routes: [t-junction/cavs.rou.xml]
  demand: {period: 2.5, fringe_factor: 10, vtype: mix}
  step_length: 0.05
agents:
  - {id: cav1, kind: cav, vehicle: cav1, sensor: hdl-64e, mount: [0.0, 0.0, 1.8, 0, 0, 0]}
  - {id: cav2, kind: cav, vehicle: cav2, sensor: hdl-32e, mount: [0.0, 0.0, 1.8, 0, 0, 0]}
  - {id: rsu1, kind: rsu, position: [10.0, 10.0, 0.0], sensor: hdl-32e, mount: [0, 0, 5.0, 0, 0, -1.571]}
output:
  dir: out/t-junction
