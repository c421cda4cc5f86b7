#!/usr/bin/env bash
# Score a run of results/single_frame/run.sh on the held-out intersection (seed 8, the ego's
# frames, +-51.2 m): against the time-aligned boxes (the TA-COOD target) and against the ego's
# own observations (the detector's target), vehicles; copies the metrics next to this script.
# Usage: results/single_frame/score.sh [RUN_DIR] (default out/single_frame_run)
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
bin=${BIN:-$root/target/release/tacood}
run=${1:-out/single_frame_run}
val=out/single_frame/s8/val/intersection
range=--range=-51.2,-51.2,-3,51.2,51.2,1
"$bin" eval --data "$val" --detections "$run/detections.jsonl" "$range" --out "$run/aligned"
"$bin" eval --data "$val" --detections "$run/detections.jsonl" "$range" --truth observed --out "$run/observed"
cp "$run/aligned/metrics.json" "$(dirname "$0")/metrics-aligned.json"
cp "$run/observed/metrics.json" "$(dirname "$0")/metrics-observed.json"
cp "$run/loss.png" "$(dirname "$0")/loss.png"
