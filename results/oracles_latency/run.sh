#!/usr/bin/env bash
# Reference detectors on the shipped scenarios at communication latency 0, 100 and 200 ms
# (the paper's Table 3 layout). Frames are generated once per scenario and latency, then each
# oracle re-scores them. Usage: results/oracles_latency/run.sh [DURATION] (default 30 s).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
dur=${1:-30}
work=${WORK:-$root/out/oracles_latency}
# Outputs do not depend on the build profile; BIN picks another binary.
bin=${BIN:-$root/target/release/tacood}
[ -n "${BIN:-}" ] || cargo build --release --quiet --manifest-path "$root/Cargo.toml"
for sc in intersection t-junction roundabout; do
  for lat in 0 0.1 0.2; do
    for m in oracle-aligned oracle-observed oracle-extrapolated; do
      "$bin" run "$root/scenarios/$sc.yaml" --quiet --out "$work/$sc-$lat" \
        --set duration="$dur" --set warmup=5 --set communication.latency="$lat" --set perception.model="$m" >/dev/null
      cp "$work/$sc-$lat/metrics.json" "$work/$sc-$lat/metrics-$m.json"
    done
    rm -rf "$work/$sc-$lat/run"   # the point clouds (about 1 GB per run) are not kept
  done
done
python3 "$(dirname "$0")/table.py" "$work" "$dur" > "$(dirname "$0")/table.md"
cat "$(dirname "$0")/table.md"
