"""PyTorch CPU reference timings for `tacood bench perception`.

Reads the kernel maps exported by the Rust side (cases.json + .npy files in the given folder),
runs the same gather-matmul-scatter sparse convolution (index_select, mm, index_add_) and SDPA
attention with projections, forward and forward+backward, and prints one JSON object.
Usage: sparse_bench.py <folder> <reps> <threads>
"""
import json
import statistics
import sys
import time

import numpy as np
import torch
import torch.nn.functional as F


def timed(reps, fn):
    fn(True)
    fwd, tot = [], []
    for _ in range(reps):
        t = time.perf_counter()
        fn(False)
        fwd.append((time.perf_counter() - t) * 1e3)
        t = time.perf_counter()
        fn(True)
        tot.append((time.perf_counter() - t) * 1e3)
    return {"forward_ms": statistics.median(fwd), "total_ms": statistics.median(tot)}


def conv_case(folder, c, reps):
    load = lambda s: torch.from_numpy(np.load(f"{folder}/{c['prefix']}_{s}.npy"))
    ins, outs, start = load("in"), load("out"), load("start").tolist()
    k = len(start) - 1
    pairs = [(ins[start[i]:start[i + 1]], outs[start[i]:start[i + 1]]) for i in range(k) if start[i + 1] > start[i]]
    kidx = [i for i in range(k) if start[i + 1] > start[i]]
    x = torch.randn(c["n_in"], c["c_in"], requires_grad=True)
    w = (torch.randn(k, c["c_in"], c["c_out"]) * 0.1).requires_grad_()
    r = torch.randn(c["n_out"], c["c_out"])

    def run(backward):
        out = x.new_zeros(c["n_out"], c["c_out"])
        for ki, (i, o) in zip(kidx, pairs):
            out.index_add_(0, o, x.index_select(0, i) @ w[ki])
        loss = (out * r).sum()
        if backward:
            x.grad = None
            w.grad = None
            loss.backward()
        else:
            loss.item()

    return timed(reps, run)


def attention_case(a, reps):
    h, lq, lk, d = a["heads"], a["lq"], a["lk"], a["d"]
    proj = [torch.nn.Linear(d, d) for _ in range(4)]
    q_in = torch.randn(1, lq, d, requires_grad=True)
    kv_in = torch.randn(1, lk, d, requires_grad=True)
    r = torch.randn(1, lq, d)
    split = lambda t, l: t.view(1, l, h, d // h).transpose(1, 2)

    def run(backward):
        q = split(proj[0](q_in), lq)
        k = split(proj[1](kv_in), lk)
        v = split(proj[2](kv_in), lk)
        o = F.scaled_dot_product_attention(q, k, v).transpose(1, 2).reshape(1, lq, d)
        loss = (proj[3](o) * r).sum()
        if backward:
            loss.backward()
        else:
            loss.item()

    return timed(reps, run)


def main():
    folder, reps, threads = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    meta = json.load(open(f"{folder}/cases.json"))
    result = {
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
        "convs": [conv_case(folder, c, reps) for c in meta["convs"]],
        "attention": attention_case(meta["attention"], reps),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
