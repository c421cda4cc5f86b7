#!/usr/bin/env bash
# The single-frame detector (perception/config/single_frame.yaml): frames of the three shipped
# scenarios with seeds 1 and 2 (train; every agent's revolutions), the intersection with seed 8
# (held out, the ego's frames), then training, which resumes from the last checkpoint under OUT.
# Usage: results/single_frame/run.sh [tacood train flags, e.g. --steps N]
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
bin=${BIN:-$root/target/release/tacood}
[ -n "${BIN:-}" ] || cargo build --release --quiet
for seed in 1 2; do
  for sc in intersection t-junction roundabout; do
    [ -f out/single_frame/s$seed/train/$sc/frames.jsonl ] ||
      "$bin" generate scenarios/$sc.yaml --out out/single_frame/s$seed --split train --set seed=$seed --quiet
  done
done
[ -f out/single_frame/s8/val/intersection/frames.jsonl ] ||
  "$bin" generate scenarios/intersection.yaml --out out/single_frame/s8 --split val --set seed=8 --quiet
"$bin" train --config perception/config/single_frame.yaml --out "${OUT:-out/single_frame_run}" --resume "$@"
