#!/usr/bin/env bash
# The closed-loop study: the ACC ego (control.ego=acc) on the intersection and the T-junction,
# fed by each reference detector at latency 0 / 100 / 200 ms, several seeds; then table.py.
# Usage: results/closed_loop/run.sh [OUT] (default out/closed_loop); resumable: a run whose
# metrics.json says complete is skipped.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../.." && pwd)
out=${1:-$repo/out/closed_loop}
cargo build --release --manifest-path "$repo/Cargo.toml" -q
bin=$repo/target/release/tacood
seeds=${SEEDS:-"1 2 3"}
for scenario in intersection t-junction t-junction-brake; do
  for seed in $seeds; do
    for model in none oracle-aligned oracle-observed oracle-extrapolated; do
      for latency in 0.0 0.1 0.2; do
        # A blind ego does not depend on latency.
        [ "$model" = none ] && [ "$latency" != 0.0 ] && continue
        dir=$out/$scenario/seed$seed/$model/lat$latency
        mkdir -p "$(dirname "$dir")"
        if grep -q '"complete": true' "$dir/metrics.json" 2>/dev/null; then continue; fi
        "$bin" run "$repo/scenarios/$scenario.yaml" --out "$dir" --quiet \
          --set control.ego=acc --set seed="$seed" --set perception.model="$model" \
          --set communication.latency="$latency" > "$dir.log" 2>&1 || echo "failed: $dir"
      done
    done
  done
done
python3 "$here/table.py" "$out" > "$here/table.md"
