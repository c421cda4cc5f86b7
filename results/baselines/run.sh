#!/usr/bin/env bash
# The paper's Table 1 comparison on our data: three frameworks with the same TempFusion, RoI head,
# LQDet/GQDet and training, differing in front end and SpatialFusion (streamlts.md):
#   streamlts   MinkUnet voxel encoder-decoder (backbone.kind: minkunet), attention fusion
#   fcooper     pillars + sparse 2-D convs     (backbone.kind: pillars),  max-out fusion
#   attnfusion  VoxelNet-like voxel encoder    (backbone.kind: voxelnet), attention fusion
# Each at the same budget: the single-frame detector (front end + RoI head) trained from scratch
# for SF_STEPS steps (default 4000) with perception/config/single_frame.yaml's schedule, then the
# sequence stage (TempFusion + SpatialFusion, front end frozen) for SEQ_STEPS steps (default 1500)
# from perception/config/streamlts_cpu.yaml, scored on the held-out split at latency 0/100/200 ms.
# Usage: results/baselines/run.sh [streamlts|fcooper|attnfusion ...]; out/baselines/<run>/.
# Each phase resumes from its latest checkpoint. TACOOD_BIN=path runs that binary instead.
set -euo pipefail
cd "$(dirname "$0")/../.."
bin=${TACOOD_BIN:-./target/release/tacood}
[ -z "${TACOOD_BIN:-}" ] && cargo build --release --quiet
sf_steps=${SF_STEPS:-4000}
seq_steps=${SEQ_STEPS:-1500}
root=out/baselines
set_key() { # file, sed expression, line that must then exist
  sed -i "$2" "$1"
  grep -qF -- "$3" "$1" || { echo "$1: could not set '$3'" >&2; exit 2; }
}
runs=("$@")
[ ${#runs[@]} -eq 0 ] && runs=(streamlts fcooper attnfusion)
for run in "${runs[@]}"; do
  case $run in
    streamlts) kind=minkunet; fusion=attention ;;
    fcooper) kind=pillars; fusion=maxout ;;
    attnfusion) kind=voxelnet; fusion=attention ;;
    *) echo "unknown run $run (streamlts, fcooper or attnfusion)" >&2; exit 2 ;;
  esac
  dir=$root/$run
  mkdir -p "$dir/configs"
  sf=$dir/configs/single_frame.yaml
  sq=$dir/configs/sequence.yaml
  cp perception/config/single_frame.yaml "$sf"
  cp perception/config/streamlts_cpu.yaml "$sq"
  for cfg in "$sf" "$sq"; do
    if [ "$kind" != minkunet ]; then
      set_key "$cfg" "s/^backbone:$/&\n  kind: $kind/" "  kind: $kind"
    fi
    if [ "$kind" = pillars ]; then # one z level: pillars over the whole height range
      set_key "$cfg" "s/^    voxel_size: \[0.4, 0.4, 0.4\]$/    voxel_size: [0.4, 0.4, 4.0]/" "    voxel_size: [0.4, 0.4, 4.0]"
    fi
  done
  set_key "$sf" "s/^  steps: 16000$/  steps: $sf_steps/" "  steps: $sf_steps"
  set_key "$sq" "s/^  steps: 5000$/  steps: $seq_steps/" "  steps: $seq_steps"
  set_key "$sq" "s/^  spatial_keys: zero_padded .*$/  spatial_keys: masked/" "  spatial_keys: masked"
  weights=$dir/single_frame/checkpoints/step-$(printf %06d "$sf_steps")/params.safetensors
  set_key "$sq" "s|^  single_frame_weights: .*$|  single_frame_weights: $weights|" "  single_frame_weights: $weights"
  if [ "$fusion" != attention ]; then
    set_key "$sq" "s/^  spatial_keys: masked$/&\n  spatial_fusion: $fusion/" "  spatial_fusion: $fusion"
  fi
  for phase in single_frame sequence; do
    out=$dir/$phase
    resume=()
    [ -d "$out/checkpoints" ] && resume=(--resume)
    # The run's own report (steps, seconds a step, peak RSS) is kept beside its outputs.
    "$bin" train --config "$dir/configs/$phase.yaml" --out "$out" "${resume[@]}" 2>&1 | tee "$dir/$phase.log"
  done
done
