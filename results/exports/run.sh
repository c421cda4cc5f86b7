#!/usr/bin/env bash
# The exact commands behind results/exports/verify_output.txt. Needs the release binary, a
# Python env with libsumo (TACOOD_PYTHON_ENV), a second env with the loaders' dependencies
# (LOADERS_PY: numpy<2, open3d, pyyaml, scipy, plyfile, opencv-python-headless, matplotlib<3.9,
# pillow, tqdm, rich, shapely, python-lzf, cython, torch) and checkouts of OpenCOOD (with its
# box_overlaps extension built: `python opencood/utils/setup.py build_ext --inplace`) and
# CoSense3D. Usage: run.sh OUT OPENCOOD COSENSE3D
set -euo pipefail
out=$1; opencood=$2; cosense3d=$3
bin=target/release/tacood
gen() { "$bin" generate "$@" --format opv2v --format cosense3d --quiet; }
# Every shipped scenario, about two seconds of frames each.
gen scenarios/intersection.yaml --out "$out/ship" --set duration=17
gen scenarios/roundabout.yaml --out "$out/ship" --set duration=7
gen scenarios/t-junction.yaml --out "$out/ship" --set duration=7
# A CAV that leaves the communication range (cav2 drives from 18 m to 23 m away).
gen scenarios/intersection.yaml --out "$out/leaves" --set duration=16.1 \
  --set communication.range=20.0 \
  --set 'agents=[{id: cav1, kind: cav, vehicle: cav1, sensor: hdl-32e, mount: [0, 0, 1.8, 0, 0, 0]}, {id: cav2, kind: cav, vehicle: cav2, sensor: hdl-32e, mount: [0, 0, 1.8, 0, 0, 0]}]'
# Two RSUs (OpenCOOD's folder order would otherwise make RSU -2 the ego).
gen scenarios/t-junction.yaml --out "$out/two_rsus" --set duration=7 \
  --set 'agents=[{id: cav1, kind: cav, vehicle: cav1, sensor: hdl-32e, mount: [0, 0, 1.8, 0, 0, 0]}, {id: cav2, kind: cav, vehicle: cav2, sensor: hdl-32e, mount: [0, 0, 1.8, 0, 0, 0]}, {id: rsu1, kind: rsu, position: [-110.0, 8.0, 0.0], sensor: hdl-32e, mount: [0, 0, 5.0, 0, 0, 0]}, {id: rsu2, kind: rsu, position: [-100.0, -8.0, 0.0], sensor: hdl-32e, mount: [0, 0, 5.0, 0, 0, 0]}]'
"${LOADERS_PY:-python3}" results/exports/verify_loaders.py --opencood "$opencood" --cosense3d "$cosense3d" \
  "$out/ship" "$out/leaves" "$out/two_rsus"
