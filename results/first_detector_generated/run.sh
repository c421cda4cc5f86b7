#!/usr/bin/env bash
# The first detector trained on generated LiDAR frames instead of synthetic scenes.
# Train: the ego (cav1, HDL-64E) of the three shipped scenarios; held out: the intersection
# with another seed (other traffic). Frames go to out/first_detector/ (about 3.5 GB).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
bin=${BIN:-$root/target/release/tacood}
[ -n "${BIN:-}" ] || cargo build --release --quiet
ego='agents=[{id: cav1, kind: cav, vehicle: cav1, sensor: hdl-64e, mount: [0, 0, 1.8, 0, 0, 0]}]'
for sc in intersection t-junction roundabout; do
  [ -f out/first_detector/train/$sc/frames.jsonl ] || "$bin" generate scenarios/$sc.yaml --out out/first_detector --split train --set "$ego" --quiet
done
[ -f out/first_detector/val/intersection/frames.jsonl ] || "$bin" generate scenarios/intersection.yaml --out out/first_detector --split val --set "$ego" --set seed=8 --quiet
"$bin" train --config perception/config/first_detector_generated.yaml --out "${OUT:-out/first_detector_run}" --resume "$@"
