#!/bin/bash
cd "$(dirname "$0")/../.."
for r in 1 2 3 4; do
  for b in base p; do
    o=out/ab/ab2_${b}_$r
    echo "$(date -u +%H:%M:%S) $b run $r load $(cut -d' ' -f1 /proc/loadavg)"
    out/bin/tacood_$b bench perception --reps 7 --rounds 3 --threads 2 --out $o.md > $o.log 2>&1
    grep -E "vs_pytorch|vs_sdpa|forward_ms|frames_per" $o.log | tr '\n' ' '; echo
  done
done
