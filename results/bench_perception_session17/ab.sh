#!/bin/bash
# Alternating A/B of `tacood bench perception` binaries (session 17): base = commit 07da913,
# rg = the fused row kernel for the forward and dx (row_gemm), rgw = rg with the fused weight
# gradient (outer_sum). Binaries are copies in out/bin/tacood.<name>; tables in this folder.
# Usage: [FIRST=n] results/bench_perception_session17/ab.sh [rounds] [names...] (FIRST: the
# number of the first round, so that a later call adds rounds instead of overwriting them)
cd "$(dirname "$0")/../.."
rounds=${1:-3}
shift
names=("${@:-base rg rgw}")
read -r -a names <<< "${names[*]}"
dir=results/bench_perception_session17
for r in $(seq "${FIRST:-1}" "$((${FIRST:-1} + rounds - 1))"); do
  for b in "${names[@]}"; do
    o=$dir/${b}_$r
    echo "$(date -u +%H:%M:%S) $b run $r load $(cut -d' ' -f1 /proc/loadavg)"
    out/bin/tacood.$b bench perception --reps 7 --rounds 3 --threads 2 --out $o.md > /tmp/ab_${b}_${r}.log 2>&1
    grep -E "vs_pytorch|vs_sdpa|forward_ms=|frames_per_second=" /tmp/ab_${b}_${r}.log | tr '\n' ' '; echo
  done
done
