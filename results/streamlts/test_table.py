#!/usr/bin/env python3
"""The test split's table (results/streamlts/README.md) from results/streamlts/test_split.sh's
outputs: one row per dataset and model, then each model's mean over the latency-0 datasets.

Usage: results/streamlts/test_table.py out/streamlts/test. Prints Markdown."""
import json
import os
import sys

KEYS = ["AP@0.3", "AP@0.5", "AP@0.7", "AP@0.7/static", "AP@0.7/slow", "AP@0.7/fast"]


def fmt(v):
    return "n/a" if v is None else f"{v:.1f}"


def main(root):
    rows, means = [], {}
    for name in sorted(os.listdir(root)):
        d = os.path.join(root, name)
        if not os.path.isdir(d):
            continue
        for model in sorted(os.listdir(d)):
            p = os.path.join(d, model, "metrics.json")
            if not os.path.exists(p):
                continue
            with open(p) as f:
                m = json.load(f)
            rows.append((name, model, m))
            if "latency" not in name:
                means.setdefault(model, []).append(m)
    print("| dataset | model | frames | vehicles | " + " | ".join(KEYS) + " | predictions |")
    print("|---|---|---|---|" + "---|" * len(KEYS) + "---|")
    for name, model, m in rows:
        vals = " | ".join(fmt(m.get(k)) for k in KEYS)
        print(f"| {name} | {model} | {m['num_frames']} | {m['num_gt']} | {vals} | {m['num_pred']} |")
    for model, ms in sorted(means.items()):
        vals = []
        for k in KEYS:
            xs = [m[k] for m in ms if m.get(k) is not None]
            vals.append(fmt(sum(xs) / len(xs)) if xs else "n/a")
        print(f"| **mean of {len(ms)} (latency 0)** | {model} | | | " + " | ".join(vals) + " | |")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "out/streamlts/test")
