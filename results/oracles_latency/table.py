"""Collect metrics-<model>.json of run.sh into Markdown tables (paper Table 3 layout)."""
import json, os, platform, sys, datetime

work, dur = sys.argv[1], sys.argv[2]
models = ["oracle-aligned", "oracle-observed", "oracle-extrapolated"]
lats = ["0", "0.1", "0.2"]
cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), platform.processor())
f = lambda v: "n/a" if v is None else f"{v:.1f}"
print("# Reference detectors against latency\n")
print(f"Command: `results/oracles_latency/run.sh {dur}` ({dur} s per scenario, warm-up 5 s, 10 Hz ego frames, exact per-column timing).  ")
print(f"Machine: {os.cpu_count()} cores ({cpu}), date {datetime.date.today()}.  ")
print("AP in percent, rotated BEV IoU, evaluation range +-51.2 m (x, y), z in [-3, 1] m, ego frame at t_aligned (scan end).  ")
print("Headline: vehicles (car, truck, bus, motorcycle) as the paper scores them; ground truth of other classes is ignored.")
print("`vru` (pedestrians, bicycles) and `all` (every class as one, the measure of this table before class groups) are")
print("the `groups` entries of the same metrics.json. Longitudinal bias: mean signed error along the heading of the")
print("true positives at IoU 0.5 of moving vehicles (slow and fast bins), at 0 ms. n/a: no object of the group.\n")


def load(sc, lat, m):
    return json.load(open(os.path.join(work, f"{sc}-{lat}", f"metrics-{m}.json")))


for sc in ["intersection", "t-junction", "roundabout"]:
    print(f"## {sc}\n")
    print("| model | " + " | ".join(f"vehicle AP@0.5 / 0.7 at {int(float(l)*1000)} ms" for l in lats)
          + " | vru AP@0.5 / 0.7 at 0 ms | all AP@0.5 / 0.7 at 0 ms | longitudinal bias (m) | vehicles | vru |")
    print("|---|" + "---|" * (len(lats) + 5))
    for m in models:
        cells = []
        for l in lats:
            d = load(sc, l, m)
            cells.append(f"{f(d.get('AP@0.5'))} / {f(d.get('AP@0.7'))}")
        d = load(sc, "0", m)
        g = d.get("groups", {})
        vru, alls = g.get("vru", {}), g.get("all", {})
        cells.append(f"{f(vru.get('AP@0.5'))} / {f(vru.get('AP@0.7'))}")
        cells.append(f"{f(alls.get('AP@0.5'))} / {f(alls.get('AP@0.7'))}")
        tp = d.get("tp_errors", {})
        moving = [tp.get(b) for b in ("slow", "fast") if tp.get(b)]
        n = sum(e["count"] for e in moving)
        bias = sum(e["longitudinal_bias"] * e["count"] for e in moving) / n if n else None
        cells.append("n/a" if bias is None else f"{bias:+.2f}")
        print(f"| {m} | " + " | ".join(cells) + f" | {d.get('num_gt', '')} | {vru.get('num_gt', 0)} |")
    print()
