#!/usr/bin/env python3
"""AP against communication latency (the paper's Table 3 as a picture) on the held-out
intersection (seed 8): results/streamlts/ap_latency.png.

Usage: results/streamlts/plot_latency.py. Reads the committed metrics files: the shipped model
(stage4/), the 1,500-step Table 2/3 runs (ablations_1500/<run>/) and the single-frame detector
(single_frame/finetune/metrics-aligned.json, ego only, so flat). matplotlib from the project's
.venv (`.venv/bin/python results/streamlts/plot_latency.py`)."""
import json
import os

HERE = os.path.dirname(os.path.abspath(__file__))
SINGLE = os.path.join(HERE, "..", "single_frame", "finetune", "metrics-aligned.json")
RUNS = [("stage4", "StreamLTS shipped (stage 4)", "-", "s"),
        ("ablations_1500/full", "full, 1,500 steps", "--", "o"),
        ("ablations_1500/frame_wise", "frame-wise time, 1,500 steps", "--", "^"),
        ("ablations_1500/no_tempfusion", "no TempFusion, 1,500 steps", "--", "v"),
        ("ablations_1500/no_training_latency", "no training latency, 1,500 steps", "--", "x"),
        ("ablations_1500/no_global_attention", "no global attention, 1,500 steps", "--", "d")]
LATENCIES = [0, 100, 200]


def load(path):
    with open(path) as f:
        return json.load(f)


def main():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8), sharex=True)
    for ax, key in zip(axes, ["AP@0.5", "AP@0.7"]):
        for run, label, style, marker in RUNS:
            paths = [os.path.join(HERE, run, f"metrics_latency{ms}.json") for ms in LATENCIES]
            if not all(os.path.exists(p) for p in paths):
                continue
            ax.plot(LATENCIES, [load(p)[key] for p in paths], style, marker=marker, label=label)
        if os.path.exists(SINGLE):
            ax.axhline(load(SINGLE)[key], color="gray", linestyle=":", label="single-frame (ego only)")
        ax.set_title(f"{key}, vehicles, time-aligned boxes")
        ax.set_xlabel("cooperators' latency, ms")
        ax.set_ylabel(f"{key} (%)")
        ax.set_xticks(LATENCIES)
        ax.grid(alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=8, loc="lower center", ncol=4)
    fig.suptitle("Held-out intersection, seed 8 (results/streamlts)")
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    out = os.path.join(HERE, "ap_latency.png")
    tmp = out + ".tmp.png"
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, out)
    print(out)


if __name__ == "__main__":
    main()
