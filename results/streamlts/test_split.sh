#!/usr/bin/env bash
# The test split: scenarios and seeds never trained on, each generated, detected by every model
# and scored (vehicles, time-aligned boxes, +-51.2 m, as the training's held-out score).
#   intersection seeds 7 (the demo's), 9 and 10; t-junction and roundabout seed 8;
#   merge (highway-env, a scenario never in training); the intersection seed 7 again with
#   100 and 200 ms of communication latency.
# Training used seeds 1 and 2 of intersection, t-junction and roundabout; seed 8 of the
# intersection is the training's validation folder, so it is not in this split.
# Usage: results/streamlts/test_split.sh [NAME=WEIGHTS.safetensors ...]
#   default models: single-frame=perception/weights/single_frame_cpu.safetensors and
#   streamlts=perception/weights/streamlts_cpu.safetensors.
# Writes out/streamlts/test/<dataset>/<model>/{detections.jsonl,metrics.json}; a dataset's
# point clouds are deleted once every model has detected it (KEEP=1 keeps them). A model
# already scored on a dataset is skipped, so the script resumes and adds models.
# TACOOD_BIN=path runs that binary instead of building the release one.
set -euo pipefail
cd "$(dirname "$0")/../.."
bin=${TACOOD_BIN:-./target/release/tacood}
[ -z "${TACOOD_BIN:-}" ] && cargo build --release --quiet
models=("$@")
[ ${#models[@]} -eq 0 ] && models=(
  single-frame=perception/weights/single_frame_cpu.safetensors
  streamlts=perception/weights/streamlts_cpu.safetensors
)
range=-51.2,-51.2,-3,51.2,51.2,1
root=out/streamlts/test
# dataset name, scenario file, --set overrides
datasets=(
  "intersection_s7|scenarios/intersection.yaml|seed=7"
  "intersection_s9|scenarios/intersection.yaml|seed=9"
  "intersection_s10|scenarios/intersection.yaml|seed=10"
  "t-junction_s8|scenarios/t-junction.yaml|seed=8"
  "roundabout_s8|scenarios/roundabout.yaml|seed=8"
  "merge_s15|scenarios/merge.yaml|seed=15"
  "intersection_s7_latency100|scenarios/intersection.yaml|seed=7 communication.latency=0.1"
  "intersection_s7_latency200|scenarios/intersection.yaml|seed=7 communication.latency=0.2"
)
for entry in "${datasets[@]}"; do
  IFS='|' read -r name scenario sets <<< "$entry"
  todo=()
  for m in "${models[@]}"; do
    [ -f "$root/$name/${m%%=*}/metrics.json" ] || todo+=("$m")
  done
  [ ${#todo[@]} -eq 0 ] && { echo "$name: every model scored"; continue; }
  gen=$root/$name/data
  sc=$(basename "$scenario" .yaml)
  if [ ! -f "$gen/test/$sc/frames.jsonl" ]; then
    rm -rf "$gen"
    args=()
    for s in $sets; do args+=(--set "$s"); done
    echo "$name: generating"
    "$bin" generate "$scenario" --out "$gen" --split test "${args[@]}" --quiet
  fi
  for m in "${todo[@]}"; do
    model=${m%%=*} weights=${m#*=}
    out=$root/$name/$model
    mkdir -p "$out"
    echo "$name: $model"
    "$bin" detect --data "$gen/test/$sc" --weights "$weights" --out "$out/detections.jsonl" --log warn
    "$bin" eval --data "$gen/test/$sc" --detections "$out/detections.jsonl" --range="$range" \
      --out "$out" --log warn > "$out/eval.txt"
  done
  # The ground truth stays for re-scoring; the point clouds go.
  cp "$gen/test/$sc/frames.jsonl" "$root/$name/frames.jsonl"
  [ "${KEEP:-0}" = 1 ] || rm -rf "$gen"
done
python3 results/streamlts/test_table.py "$root"
