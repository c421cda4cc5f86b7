#!/usr/bin/env bash
# StreamLTS sequence training on the generated scenarios, and the paper's Table 2 ablations
# that change the fusion (each trained the same way, from the same frozen front end).
# Usage: results/streamlts/train.sh [full|stage2|no_tempfusion|frame_wise|no_global_attention ...]
# `full` (stage 1, perception/config/streamlts_cpu.yaml) then `stage2`
# (perception/config/streamlts_cpu_stage2.yaml, from full's weights) made the shipped model.
# Each run resumes from its latest checkpoint when its folder under out/streamlts/ has one.
# The datasets: results/single_frame/README.md (out/single_frame/s{1,2}/train, s8/val).
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo build --release --quiet
base=perception/config/streamlts_cpu.yaml
mkdir -p out/streamlts/configs
for run in "${@:-full}"; do
  cfg=out/streamlts/configs/$run.yaml
  case $run in
    full) cp "$base" "$cfg" ;;
    stage2) cp perception/config/streamlts_cpu_stage2.yaml "$cfg" ;;
    no_tempfusion) sed 's/^    temp_fusion: true /    temp_fusion: false/' "$base" > "$cfg" ;;
    frame_wise) sed 's/^    time: point_wise /    time: frame_wise/' "$base" > "$cfg" ;;
    no_global_attention) sed 's/^    global_attention: true /    global_attention: false/' "$base" > "$cfg" ;;
    no_training_latency) sed 's/^  latency_frames: \[0, 1, 2\]/  latency_frames: [0]/' "$base" > "$cfg" ;;
    *) echo "unknown run $run" >&2; exit 2 ;;
  esac
  if cmp -s "$base" "$cfg" && [ "$run" != full ] && [ "$run" != stage2 ]; then echo "$run: the switch was not found in $base" >&2; exit 2; fi
  out=out/streamlts/$run
  resume=()
  [ -d "$out/checkpoints" ] && resume=(--resume)
  ./target/release/tacood train --config "$cfg" --out "$out" "${resume[@]}"
done
