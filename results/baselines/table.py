#!/usr/bin/env python3
"""Table 1 (baselines with the same TempFusion) and the efficiency figure of
results/baselines/README.md, from `results/baselines/run.sh`'s runs and the front-end benches.

Usage: results/baselines/table.py [OUT_ROOT] (default out/baselines). Reads per run
OUT_ROOT/<run>/sequence/metrics_latency{0,100,200}.json, .../metrics_ego_only.json,
OUT_ROOT/<run>/single_frame/metrics.json, the runs' logs (<phase>.log: s/step, peak memory)
and results/baselines/bench_<run>.md (`tacood bench backbone`). Prints Markdown and writes
results/baselines/efficiency.png (matplotlib, from the project's .venv)."""
import json
import os
import re
import sys

RUNS = [("fcooper", "Fcooper", "pillars + sparse 2-D convs", "max-out"),
        ("attnfusion", "AttnFusion", "VoxelNet-like sparse 3-D encoder", "attention"),
        ("streamlts", "StreamLTS", "MinkUnet", "attention")]
HERE = os.path.dirname(os.path.abspath(__file__))


def load(path):
    with open(path) as f:
        return json.load(f)


def fmt(v):
    return "n/a" if v is None else f"{v:.1f}"


def log_figures(path):
    """(s/step, peak MiB, parameters) printed by `tacood train`, or Nones."""
    if not os.path.exists(path):
        return None, None, None
    text = open(path).read()
    step = re.search(r"\(([0-9.]+) s/step\)", text)
    peak = re.search(r"peak memory \(VmHWM\): ([0-9.]+) MiB", text)
    params = re.search(r"parameters: ([0-9]+)", text)
    return (float(step.group(1)) if step else None, float(peak.group(1)) if peak else None,
            int(params.group(1)) if params else None)


def bench_figures(path):
    """{'parameters', 'input', 'forward', 'total', 'peak'} from a `tacood bench backbone` report."""
    if not os.path.exists(path):
        return None
    text = open(path).read()
    row = lambda label: re.search(r"\| " + re.escape(label) + r"[^|]*\| ([0-9.]+) \|", text)
    keys = {"parameters": "trainable parameters", "input": "input cells", "forward": "forward,",
            "total": "forward + backward", "peak": "peak memory"}
    out = {k: float(row(v).group(1)) for k, v in keys.items() if row(v)}
    return out if len(out) == len(keys) else None


def main(argv):
    root = argv[0] if argv else "out/baselines"
    rows, points = [], []
    print("| framework | front end | fusion | single-frame AP@0.5 / 0.7 (ego) | ego only AP@0.5 / 0.7 "
          "| latency 0 AP@0.5 / 0.7 | 100 ms | 200 ms | AP@0.7 static / slow / fast (latency 0) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for run, name, front, fusion in RUNS:
        seq = os.path.join(root, run, "sequence")
        if not os.path.exists(os.path.join(seq, "metrics_latency0.json")):
            continue
        sf_path = os.path.join(root, run, "single_frame", "metrics.json")
        sf = load(sf_path) if os.path.exists(sf_path) else {}
        m = {ms: load(os.path.join(seq, f"metrics_latency{ms}.json")) for ms in ("0", "100", "200")}
        ego = load(os.path.join(seq, "metrics_ego_only.json"))
        pair = lambda d: f"{fmt(d.get('AP@0.5'))} / {fmt(d.get('AP@0.7'))}"
        m0 = m["0"]
        print(f"| {name} | {front} | {fusion} | {pair(sf)} | {pair(ego)} | {pair(m0)} | {pair(m['100'])} "
              f"| {pair(m['200'])} | {fmt(m0.get('AP@0.7/static'))} / {fmt(m0.get('AP@0.7/slow'))} / "
              f"{fmt(m0.get('AP@0.7/fast'))} |")
        sf_step, sf_peak, sf_params = log_figures(os.path.join(root, run, "single_frame.log"))
        sq_step, sq_peak, sq_params = log_figures(os.path.join(root, run, "sequence.log"))
        bench = bench_figures(os.path.join(HERE, f"bench_{run}.md"))
        rows.append((name, sf_params, sf_step, sf_peak, sq_params, sq_step, sq_peak, bench))
        if bench:
            points.append((name, bench, m0.get("AP@0.5"), m0.get("AP@0.7")))
    print()
    print("| framework | front end: trainable parameters (bench) | input cells (bench scan) "
          "| training step fwd+bwd ms (bench) | peak memory MiB (bench) | epoch of the front end, min "
          "(5,003 revolutions x bench step) | single-frame run: s/step, peak MiB | sequence run: "
          "trainable parameters, s/step, peak MiB |")
    print("|---|---|---|---|---|---|---|---|")
    for name, sfp, sfs, sfm, sqp, sqs, sqm, b in rows:
        b = b or {}
        epoch = fmt(b["total"] * 5003 / 60e3) if "total" in b else "n/a"
        print(f"| {name} | {int(b['parameters']) if 'parameters' in b else 'n/a'} | "
              f"{int(b['input']) if 'input' in b else 'n/a'} | {fmt(b.get('total'))} | {fmt(b.get('peak'))} "
              f"| {epoch} | {sfs if sfs is not None else 'n/a'}, {fmt(sfm)} | "
              f"{sqp if sqp is not None else 'n/a'}, {sqs if sqs is not None else 'n/a'}, {fmt(sqm)} |")
    if points:
        plot(points, os.path.join(HERE, "efficiency.png"))


def plot(points, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    xs = [("peak memory of a front-end training step, MiB", lambda b: b["peak"]),
          ("front-end epoch, min (5,003 revolutions)", lambda b: b["total"] * 5003 / 60e3)]
    for ax, (label, fx) in zip(axes, xs):
        for name, b, ap5, ap7 in points:
            x = fx(b)
            ax.scatter([x], [ap7], marker="s", s=60, label=f"{name} AP@0.7")
            ax.scatter([x], [ap5], marker="o", s=60, facecolors="none", edgecolors="k")
            ax.annotate(name, (x, ap7), textcoords="offset points", xytext=(6, -12))
        ax.set_xlabel(label)
        ax.set_ylabel("held-out AP at latency 0, %")
        ax.grid(alpha=0.3)
    fig.suptitle("Front-end training cost against TA-COOD AP (squares AP@0.7, circles AP@0.5; CPU sizes, one seed)")
    fig.tight_layout()
    tmp = path + ".tmp.png"
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, path)


if __name__ == "__main__":
    main(sys.argv[1:])
