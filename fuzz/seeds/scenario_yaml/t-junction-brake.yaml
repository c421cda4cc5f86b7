# The T-junction's main road with a lead car ahead of the ego (cav1) that brakes hard
# three times (slowDown to 0 over 2 s, within its type's deceleration limit) and drives on; the ego follows it with the loop's ACC on its own
# detections. The closed-loop stress case of results/closed_loop/.
name: t-junction-brake
seed: 11
duration: 40.0
warmup: 4.0
traffic:
  engine: sumo
  net: t-junction/t-junction.net.xml
  additional: [common/vtypes.add.xml]
  routes: [t-junction/brake.rou.xml]
  demand: {period: 2.5, fringe_factor: 10, vtype: mix}
  step_length: 0.05
agents:
  - {id: cav1, kind: cav, vehicle: cav1, sensor: hdl-64e, mount: [0.0, 0.0, 1.8, 0, 0, 0]}
  - {id: cav2, kind: cav, vehicle: cav2, sensor: hdl-32e, mount: [0.0, 0.0, 1.8, 0, 0, 0]}
  - {id: rsu1, kind: rsu, position: [10.0, 10.0, 0.0], sensor: hdl-32e, mount: [0, 0, 5.0, 0, 0, -1.571]}
control:
  ego: acc
  scripted:
    - {vehicle: lead, at: 8.0, speed: 0.0, duration: 2.0, hold: false}
    - {vehicle: lead, at: 18.0, speed: 0.0, duration: 2.0, hold: false}
    - {vehicle: lead, at: 28.0, speed: 0.0, duration: 2.0, hold: false}
output:
  dir: out/t-junction-brake
