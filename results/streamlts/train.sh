#!/usr/bin/env bash
# StreamLTS sequence training on the generated scenarios, and the paper's Table 2 ablations
# that change the fusion (each trained the same way, from the same frozen front end).
# Usage: results/streamlts/train.sh [full|stage2|stage3|stage4|stage6|stage6c|stage7|stage4lr|stage4c|stage4v|stage5|stage3q|stage3c|stage3ng|stage3h|no_tempfusion|frame_wise|no_global_attention|
#   no_training_latency|yaw_query ...]  (yaw_query: not an ablation, the QDet heads' yaw relative
#   to each query's RoI heading, `streamlts.yaw_reference: query`)
# `full` (stage 1, perception/config/streamlts_cpu.yaml), `stage2`
# (perception/config/streamlts_cpu_stage2.yaml, from full's weights) and `stage3`
# (perception/config/streamlts_cpu_stage3.yaml, from stage 2's) and `stage4`
# (perception/config/streamlts_cpu_stage4.yaml, from stage 3's weights kept in the repository)
# made the shipped model.
# Each run resumes from its latest checkpoint when its folder under out/streamlts/ has one.
# The datasets: results/single_frame/README.md (out/single_frame/s{1,2}/train, s8/val); any the
# config names that are missing are generated first (stage 6: seeds 1 to 6, stage 7: also 11 to
# 13).
# STEPS=N trains every named run (full included) for N steps from scratch instead of the config's
# 5,000, with the shipped model's SpatialFusion (`spatial_keys: masked`), into
# out/streamlts/steps<N>/<run>: the schedule the Table 2 ablations were compared on.
set -euo pipefail
cd "$(dirname "$0")/../.."
# TACOOD_BIN=path runs that binary instead (a copy keeps a long queue of runs on one build).
bin=${TACOOD_BIN:-./target/release/tacood}
[ -z "${TACOOD_BIN:-}" ] && cargo build --release --quiet
base=perception/config/streamlts_cpu.yaml
root=out/streamlts
[ -n "${STEPS:-}" ] && root=out/streamlts/steps$STEPS
# SEED=N (with STEPS) trains with `train.seed: N` into out/streamlts/steps<N>_seed<S>/<run>: a
# second draw of initialisation and data order, to see how far runs differ by chance.
if [ -n "${SEED:-}" ]; then
  [ -n "${STEPS:-}" ] || { echo "SEED needs STEPS" >&2; exit 2; }
  root=${root}_seed$SEED
fi
mkdir -p "$root/configs"
for run in "${@:-full}"; do
  cfg=$root/configs/$run.yaml
  case $run in
    full) cp "$base" "$cfg" ;;
    stage2) cp perception/config/streamlts_cpu_stage2.yaml "$cfg" ;;
    stage3) cp perception/config/streamlts_cpu_stage3.yaml "$cfg" ;;
    stage3q) cp perception/config/streamlts_cpu_stage3q.yaml "$cfg" ;;
    stage4) cp perception/config/streamlts_cpu_stage4.yaml "$cfg" ;;
    # stage6: stage 4 trained 4000 more steps on seeds 1 to 6 of the three scenarios (session 17).
    stage6) cp perception/config/streamlts_cpu_stage6.yaml "$cfg" ;;
    # stage6c: its control, the same steps on seeds 1 and 2 only.
    stage6c) cp perception/config/streamlts_cpu_stage6_control.yaml "$cfg" ;;
    # stage7: stage 6 trained 4000 more steps on seeds 1 to 6 and 11 to 13 (session 17).
    stage7) cp perception/config/streamlts_cpu_stage7.yaml "$cfg" ;;
    # stage4lr / stage4c: the shipped stage 4 fine-tuned 2000 steps at peak 2e-4, the second
    # with the centre's regression weighed 4 times (session 14).
    stage4lr) cp perception/config/streamlts_cpu_stage4_lowlr.yaml "$cfg" ;;
    stage4c) cp perception/config/streamlts_cpu_stage4_center.yaml "$cfg" ;;
    # stage4v: as stage4lr with the velocity weighed 4 times, scored with standing_speed 2.
    stage4v) cp perception/config/streamlts_cpu_stage4_velocity.yaml "$cfg" ;;
    # stage5: the shipped stage 4 trained 2000 more steps the same way (is it still undertrained?).
    stage5)
      sed 's|^  init_from: perception/weights/streamlts_cpu_stage3.safetensors$|  init_from: perception/weights/streamlts_cpu_stage4.safetensors|' \
        perception/config/streamlts_cpu_stage4.yaml > "$cfg"
      grep -q "^  init_from: perception/weights/streamlts_cpu_stage4.safetensors$" "$cfg" || { echo "$run: init_from not set" >&2; exit 2; } ;;
    # Stage 3 (perception/weights/streamlts_cpu_stage3.safetensors) trained 2000 more steps as
    # it was trained (stage3c: what became stage 4) and without global attention (stage3ng):
    # what removing the untrained global tokens does.
    # stage3h: the same with TempFusion's heading embedding (`streamlts.heading_embedding`,
    # its layer new, from zero: `train.init_new`).
    stage3c|stage3ng|stage3h)
      sed 's|^  init_from: out/streamlts/stage2/streamlts.safetensors$|  init_from: perception/weights/streamlts_cpu_stage3.safetensors|' \
        perception/config/streamlts_cpu_stage3.yaml > "$cfg"
      grep -q "^  init_from: perception/weights/streamlts_cpu_stage3.safetensors$" "$cfg" || { echo "$run: init_from not set" >&2; exit 2; }
      if [ "$run" = stage3h ]; then
        sed -i 's/^  spatial_keys: masked$/&\n  heading_embedding: true/; s|^  init_from: perception/weights/streamlts_cpu_stage3.safetensors$|&\n  init_new: [temp_fusion.heading]|' "$cfg"
        grep -q "^  heading_embedding: true$" "$cfg" && grep -q "^  init_new: \[temp_fusion.heading\]$" "$cfg" \
          || { echo "$run: heading_embedding / init_new not set" >&2; exit 2; }
      fi
      if [ "$run" = stage3ng ]; then
        sed -i 's/^    global_attention: true /    global_attention: false/' "$cfg"
        grep -q "^    global_attention: false" "$cfg" || { echo "$run: global_attention not switched" >&2; exit 2; }
      fi ;;
    no_tempfusion) sed 's/^    temp_fusion: true /    temp_fusion: false/' "$base" > "$cfg" ;;
    frame_wise) sed 's/^    time: point_wise /    time: frame_wise/' "$base" > "$cfg" ;;
    no_global_attention) sed 's/^    global_attention: true /    global_attention: false/' "$base" > "$cfg" ;;
    no_training_latency) sed 's/^  latency_frames: \[0, 1, 2\]/  latency_frames: [0]/' "$base" > "$cfg" ;;
    yaw_query) sed 's/^  yaw_reference: absolute .*$/  yaw_reference: query/' "$base" > "$cfg" ;;
    *) echo "unknown run $run" >&2; exit 2 ;;
  esac
  if cmp -s "$base" "$cfg" && [ "$run" != full ] && [ "${run#stage}" = "$run" ]; then echo "$run: the switch was not found in $base" >&2; exit 2; fi
  if [ -n "${STEPS:-}" ]; then
    case $run in stage*) echo "$run has its own schedule; STEPS does not apply" >&2; exit 2 ;; esac
    sed -i "s/^  steps: 5000$/  steps: $STEPS/; s/^  spatial_keys: zero_padded .*$/  spatial_keys: masked/" "$cfg"
    grep -q "^  spatial_keys: masked$" "$cfg" || { echo "$run: could not set spatial_keys: masked in $cfg" >&2; exit 2; }
    grep -q "^  steps: $STEPS$" "$cfg" || { echo "$run: could not set steps: $STEPS in $cfg" >&2; exit 2; }
    if [ -n "${SEED:-}" ]; then
      sed -i "s/^  seed: 1$/  seed: $SEED/" "$cfg"
      grep -q "^  seed: $SEED$" "$cfg" || { echo "$run: could not set seed: $SEED in $cfg" >&2; exit 2; }
    fi
  fi
  # Generate the datasets the config names (out/single_frame/s<seed>/<split>/<scenario>) that
  # are not there yet, with that seed: the same bytes on any machine (about 7 GB a seed).
  grep -oE "out/single_frame/s[0-9]+/(train|val)/[a-z-]+" "$cfg" | sort -u | while read -r d; do
    [ -f "$d/frames.jsonl" ] && continue
    seed=${d#out/single_frame/s}; seed=${seed%%/*}
    split=${d%/*}; split=${split##*/}
    echo "$run: generating $d"
    "$bin" generate "scenarios/${d##*/}.yaml" --out "out/single_frame/s$seed" --split "$split" \
      --set "seed=$seed" --quiet
  done
  out=$root/$run
  resume=()
  [ -d "$out/checkpoints" ] && resume=(--resume)
  "$bin" train --config "$cfg" --out "$out" "${resume[@]}"
done
