#!/usr/bin/env bash
# The front ends' training cost for the efficiency figure: `tacood bench backbone` (forward and
# backward on the bench's street scans, one fresh process per config, so each peak memory is
# that model's alone) for the three frameworks at the CPU sizes the runs trained
# (out/baselines/<run>/configs/single_frame.yaml, made by run.sh) and at the paper's sizes
# (perception/config/paper.yaml's backbone with each kind). Run it on an otherwise idle machine.
# Writes results/baselines/bench_<run>.md and bench_<run>_paper.md.
set -euo pipefail
cd "$(dirname "$0")/../.."
bin=${TACOOD_BIN:-./target/release/tacood}
[ -z "${TACOOD_BIN:-}" ] && cargo build --release --quiet
reps=${REPS:-7}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for run in streamlts fcooper attnfusion; do
  case $run in
    streamlts) kind=minkunet ;;
    fcooper) kind=pillars ;;
    attnfusion) kind=voxelnet ;;
  esac
  cpu=out/baselines/$run/configs/single_frame.yaml
  [ -f "$cpu" ] || { echo "$cpu: run results/baselines/run.sh $run first" >&2; exit 2; }
  "$bin" bench backbone --config "$cpu" --reps "$reps" --out "results/baselines/bench_$run.md"
  paper=$tmp/paper_$run.yaml
  cp perception/config/paper.yaml "$paper"
  sed -i "s/^backbone:$/&\n  kind: $kind/" "$paper"
  if [ "$kind" = pillars ]; then
    sed -i "s/^    voxel_size: \[0.4, 0.4, 0.4\]$/    voxel_size: [0.4, 0.4, 4.0]/" "$paper"
    grep -q "voxel_size: \[0.4, 0.4, 4.0\]" "$paper" || { echo "$paper: voxel size not set" >&2; exit 2; }
  fi
  grep -q "^  kind: $kind$" "$paper" || { echo "$paper: kind not set" >&2; exit 2; }
  cp "$paper" "results/baselines/paper_$run.yaml"
  "$bin" bench backbone --config "results/baselines/paper_$run.yaml" --reps "$reps" --out "results/baselines/bench_${run}_paper.md"
done
