#!/usr/bin/env bash
# Fine-tune the single-frame detector in two stages (perception/config/single_frame_finetune1.yaml
# from the committed 16,000-step checkpoint into out/sf_ft1, then single_frame_finetune2.yaml from
# stage 1's last weights into out/sf_ft2), each resuming its own checkpoints; then score stage 2.
# The frames are those of results/single_frame/run.sh (run it first, or its frames exist).
# Usage: results/single_frame/finetune.sh
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
bin=${BIN:-$root/target/release/tacood}
[ -n "${BIN:-}" ] || cargo build --release --quiet
"$bin" train --config perception/config/single_frame_finetune1.yaml --out out/sf_ft1 --resume
"$bin" train --config perception/config/single_frame_finetune2.yaml --out out/sf_ft2 --resume
BIN=$bin "$(dirname "$0")/score.sh" out/sf_ft2
