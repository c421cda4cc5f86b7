# Signalised 4-way intersection (2 lanes per direction, 50 km/h): three CAVs crossing the
# junction and a roadside unit on a pole at its south-east corner. The default scenario.
name: intersection
seed: 7
duration: 60.0
warmup: 15.0
traffic:
  engine: sumo
  net: intersection/intersection.net.xml
  additional: [common/vtypes.add.xml]
  routes: [intersection/cavs.rou.xml]
  demand: {period: 1.5, fringe_factor: 10, vtype: mix, pedestrian_period: 6.0}
  step_length: 0.05
agents:
  - {id: cav1, kind: cav, vehicle: cav1, sensor: hdl-64e, mount: [0.0, 0.0, 1.8, 0, 0, 0]}
  - {id: cav2, kind: cav, vehicle: cav2, sensor: hdl-64e, mount: [0.0, 0.0, 1.8, 0, 0, 0]}
  - {id: cav3, kind: cav, vehicle: cav3, sensor: hdl-32e, mount: [0.0, 0.0, 1.8, 0, 0, 0]}
  - {id: rsu1, kind: rsu, position: [12.0, -12.0, 0.0], sensor: hdl-64e, mount: [0, 0, 5.0, 0, 0, 2.356]}
lidar:
  timing: exact
ground_truth:
  aligned: scan_end
communication: {latency: 0.0, range: 100.0}
output:
  dir: out/intersection
