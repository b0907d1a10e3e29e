#!/usr/bin/env python3
"""Print criterion results as Markdown tables (standard library only).

Usage: python3 bench/report.py [CRITERION_DIR]   (default: target/criterion)
Reads every <group>/<bench>/new/{benchmark,estimates}.json that `cargo bench -p regtrack-bench` wrote.
"""
import json
import sys
from pathlib import Path


def load(root):
    out = {}
    for b in Path(root).glob("**/new/benchmark.json"):
        meta = json.loads(b.read_text())
        est = json.loads((b.parent / "estimates.json").read_text())
        t = est["median"]["point_estimate"]  # ns
        tp = meta.get("throughput") or {}
        elems = tp.get("Elements")
        out[meta["full_id"]] = (t, elems)
    return out


def fmt_time(ns):
    if ns >= 1e6:
        return f"{ns / 1e6:.2f} ms"
    if ns >= 1e3:
        return f"{ns / 1e3:.2f} µs"
    return f"{ns:.0f} ns"


def main():
    root = sys.argv[1] if len(sys.argv) > 1 else "target/criterion"
    r = load(root)
    kernels = sorted({k.split("/")[0] for k in r if "/simd/" in k})
    print("| kernel | pixels | SIMD | scalar | SIMD Melem/s | scalar Melem/s | speed-up |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    for k in kernels:
        sizes = sorted({int(x.split("/")[2]) for x in r if x.startswith(k + "/simd/")})
        for n in sizes:
            s, _ = r[f"{k}/simd/{n}"]
            c, _ = r[f"{k}/scalar/{n}"]
            print(f"| {k} | {n} | {fmt_time(s)} | {fmt_time(c)} | {n / s * 1e3:.0f} | {n / c * 1e3:.0f} | {c / s:.2f}x |")
    print()
    if "iclk_iteration/simd" in r:
        s, n = r["iclk_iteration/simd"]
        c, _ = r["iclk_iteration/scalar"]
        print(f"ICLK iteration (warp, sample, residual, Jᵀr; {n} padded pixels): SIMD {fmt_time(s)}, "
              f"scalar {fmt_time(c)}, speed-up {c / s:.2f}x")
        print()
        print("| kernel | SIMD | share | scalar | share | speed-up |")
        print("| --- | ---: | ---: | ---: | ---: | ---: |")
        steps = ["warp", "sample", "residual", "jtr"]
        ts = {k: r[f"iclk_step/{k}/simd"][0] for k in steps}
        tc = {k: r[f"iclk_step/{k}/scalar"][0] for k in steps}
        for k in steps:
            print(f"| {k} | {fmt_time(ts[k])} | {100 * ts[k] / sum(ts.values()):.0f} % | {fmt_time(tc[k])} | "
                  f"{100 * tc[k] / sum(tc.values()):.0f} % | {tc[k] / ts[k]:.2f}x |")
        print()
    if "iclk_frame/50x50" in r:
        t, _ = r["iclk_frame/50x50"]
        print(f"ICLK+SSD+homography frame, 50x50: {fmt_time(t)} per update ({1e9 / t:.0f} updates/s, one thread)")
        print()
    if "batch_1000/threads_1" in r:
        t1, _ = r["batch_1000/threads_1"]
        t2, _ = r["batch_1000/threads_2"]
        print(f"Batch of 1000 trackers, one update: 1 thread {fmt_time(t1)} ({1e12 / t1:.0f} tracker-updates/s), "
              f"2 threads {fmt_time(t2)} ({1e12 / t2:.0f} tracker-updates/s), scaling {t1 / t2:.2f}x")


if __name__ == "__main__":
    main()
