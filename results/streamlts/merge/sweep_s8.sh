#!/usr/bin/env bash
# inference.merge_iou on the validation intersection (seed 8), shipped weights, session 15.
# Each variant is the shipped yaml with merge_iou (and for StreamLTS standing_speed) replaced,
# beside a link to the shipped safetensors; detections scored at +-51.2 m (vehicles).
# Needs out/single_frame/s8/val/intersection (`tacood generate scenarios/intersection.yaml
# --out out/single_frame/s8 --split val --set seed=8`). Writes out/merge/<variant>/.
# TACOOD_BIN=path runs that binary instead of building the release one.
set -euo pipefail
cd "$(dirname "$0")/../../.."
bin=${TACOOD_BIN:-./target/release/tacood}
[ -z "${TACOOD_BIN:-}" ] && cargo build --release --quiet
data=out/single_frame/s8/val/intersection
w=perception/weights
# variant | model | merge_iou (none: the line removed) | standing_speed (StreamLTS)
variants=(
  "mnone|streamlts_cpu|none|2.0" "m0.3|streamlts_cpu|0.3|2.0" "m0.4|streamlts_cpu|0.4|2.0"
  "m0.5|streamlts_cpu|0.5|2.0" "m0.6|streamlts_cpu|0.6|2.0" "m0.7|streamlts_cpu|0.7|2.0"
  "m0.5s0|streamlts_cpu|0.5|0.0" "sf_none|single_frame_cpu|none|-" "sf_m0.5|single_frame_cpu|0.5|-"
)
for v in "${variants[@]}"; do
  IFS='|' read -r name model merge standing <<< "$v"
  d=out/merge/$name
  mkdir -p "$d"
  ln -sf "$PWD/$w/$model.safetensors" "$d/w.safetensors"
  if [ "$merge" = none ]; then
    grep -v '^  merge_iou:' "$w/$model.yaml" > "$d/w.yaml"
  else
    sed "s/^  merge_iou: .*/  merge_iou: $merge/" "$w/$model.yaml" > "$d/w.yaml"
  fi
  [ "$standing" = - ] || sed -i "s/^  standing_speed: [0-9.]*/  standing_speed: $standing/" "$d/w.yaml"
  "$bin" detect --data "$data" --weights "$d/w.safetensors" --out "$d/detections.jsonl" --log warn
  "$bin" eval --data "$data" --detections "$d/detections.jsonl" --range=-51.2,-51.2,-3,51.2,51.2,1 \
    --out "$d" --log warn > "$d/eval.txt"
  echo "$name: $(head -1 "$d/eval.txt")"
done
