"""Collect metrics-<model>.json of run.sh into a Markdown table (paper Table 3 layout)."""
import json, os, platform, subprocess, sys, datetime

work, dur = sys.argv[1], sys.argv[2]
models = ["oracle-aligned", "oracle-observed", "oracle-extrapolated"]
lats = ["0", "0.1", "0.2"]
cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), platform.processor())
print(f"# Reference detectors against latency\n")
print(f"Command: `results/oracles_latency/run.sh {dur}` ({dur} s per scenario, warm-up 5 s, 10 Hz ego frames, exact per-column timing).  ")
print(f"Machine: {os.cpu_count()} cores ({cpu}), date {datetime.date.today()}.  ")
print("AP in percent, rotated BEV IoU, evaluation range +-51.2 m (x, y), z in [-3, 1] m, ego frame at t_aligned (scan end).\n")
for sc in ["intersection", "t-junction", "roundabout"]:
    print(f"## {sc}\n")
    print("| model | " + " | ".join(f"AP@0.5 / AP@0.7 at {int(float(l)*1000)} ms" for l in lats) + " | objects |")
    print("|---|" + "---|" * (len(lats) + 1))
    for m in models:
        cells, n = [], ""
        for l in lats:
            p = os.path.join(work, f"{sc}-{l}", f"metrics-{m}.json")
            d = json.load(open(p))
            f = lambda v: "n/a" if v is None else f"{v:.1f}"
            cells.append(f"{f(d.get('AP@0.5'))} / {f(d.get('AP@0.7'))}")
            n = d.get("num_gt", "")
        print(f"| {m} | " + " | ".join(cells) + f" | {n} |")
    print()
