#!/usr/bin/env bash
# A head on P~g, then StreamLTS on it. Usage: results/streamlts/global_head.sh [fine_tune|frozen]
# fine_tune (session 13, the default): the single-frame detector fine-tuned with the global
#   head's loss (perception/config/single_frame_global.yaml, into out/sf_global), then the
#   shipped stage 4 trained 2,000 more steps on that front end
#   (perception/config/streamlts_cpu_stage4g.yaml, into out/streamlts/stage4g).
# frozen (session 14): only the global head and to_global train, the rest of the shipped
#   detector frozen bit for bit (perception/config/single_frame_global_frozen.yaml, into
#   out/sf_global_frozen), then the same StreamLTS run on it
#   (perception/config/streamlts_cpu_stage4gf.yaml, into out/streamlts/stage4gf).
# Each StreamLTS run scores itself on the held-out frames at the end. Compare with
# results/streamlts/stage5 (the same 2,000 steps on the untrained P~g).
# Each run resumes from its latest checkpoint. TACOOD_BIN=path runs that binary instead.
set -euo pipefail
cd "$(dirname "$0")/../.."
bin=${TACOOD_BIN:-./target/release/tacood}
[ -z "${TACOOD_BIN:-}" ] && cargo build --release --quiet
run() { # config, out
  local resume=()
  [ -d "$2/checkpoints" ] && resume=(--resume)
  mkdir -p "$2"
  "$bin" train --config "$1" --out "$2" "${resume[@]}" 2>&1 | tee "$2.log"
}
case ${1:-fine_tune} in
  fine_tune)
    run perception/config/single_frame_global.yaml out/sf_global
    run perception/config/streamlts_cpu_stage4g.yaml out/streamlts/stage4g ;;
  frozen)
    run perception/config/single_frame_global_frozen.yaml out/sf_global_frozen
    run perception/config/streamlts_cpu_stage4gf.yaml out/streamlts/stage4gf ;;
  *) echo "unknown variant $1 (fine_tune or frozen)" >&2; exit 2 ;;
esac
