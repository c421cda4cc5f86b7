"""The closed-loop table from results/closed_loop/run.sh's runs: per scenario, model and latency,
the ego's safety summed or taken over seeds. Usage: table.py OUT > table.md"""
import glob
import json
import os
import platform
import subprocess
import sys
from collections import defaultdict

out = sys.argv[1]
rows = defaultdict(list)
for path in sorted(glob.glob(os.path.join(out, "*", "seed*", "*", "lat*", "metrics.json"))):
    m = json.load(open(path))
    scenario, seed, model, lat = path.split(os.sep)[-5:-1]
    rows[(scenario, model, float(lat[3:]))].append(m)

cpu = subprocess.run(["sh", "-c", "lscpu | sed -n 's/^Model name: *//p'"], capture_output=True, text=True).stdout.strip()
print("# Closed loop: the ACC ego on its own detections\n")
print(f"Command: `results/closed_loop/run.sh` (then `table.py`); machine: {cpu or platform.processor()}, "
      f"{os.cpu_count()} cores. Per row: runs over seeds; collisions are our box-overlap count "
      "(SUMO's count in brackets), min TTC the minimum over runs, `TTC<1s` and hard brakes summed, "
      "progress the mean fraction of the route driven, AP@0.7 the mean over runs (vehicles).\n")
print("| scenario | model | latency (s) | runs | collisions (SUMO) | min TTC (s) | TTC<1s (s) | hard brakes | progress | AP@0.7 | loop real-time factor |")
print("|---|---|---|---|---|---|---|---|---|---|---|")
order = ["none", "oracle-aligned", "oracle-observed", "oracle-extrapolated"]
for (scenario, model, lat), ms in sorted(rows.items(), key=lambda kv: (kv[0][0], order.index(kv[0][1]) if kv[0][1] in order else 9, kv[0][2])):
    s = [m.get("safety", {}) for m in ms]
    col = sum(x.get("collisions", 0) for x in s)
    sumo = sum(x.get("sumo_collisions", 0) for x in s)
    ttcs = [x["min_ttc"] for x in s if x.get("min_ttc") is not None]
    below = sum(x.get("ttc_below_1s", 0.0) for x in s)
    hard = sum(x.get("hard_brakes", 0) for x in s)
    prog = [x["progress"] for x in s if x.get("progress") is not None]
    ap = [m["AP@0.7"] for m in ms if m.get("AP@0.7") is not None]
    rtf = [m["realtime_factor"] for m in ms if "realtime_factor" in m]
    f = lambda v, d=2: "-" if v is None else f"{v:.{d}f}"
    print(f"| {scenario} | {model} | {lat:.1f} | {len(ms)} | {col} ({sumo}) | {f(min(ttcs) if ttcs else None)} | "
          f"{below:.2f} | {hard} | {f(sum(prog)/len(prog) if prog else None)} | {f(sum(ap)/len(ap) if ap else None, 1)} | "
          f"{f(sum(rtf)/len(rtf) if rtf else None, 1)} |")
