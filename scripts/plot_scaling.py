#!/usr/bin/python3
"""Scaling figure of docs/performance.md from Google Benchmark's JSON output.

    bench_engine --benchmark_filter='^Scaling/' --benchmark_repetitions=3 \
        --benchmark_out=scaling.json --benchmark_out_format=json
    plot_scaling.py scaling.json --out docs/performance/scaling.png [--table]

Left: cost per particle-step (ns, wall clock, median over repetitions)
against N for 1 and 2 threads, with and without spatial sorting. Right: the
2-thread efficiency t1 / (2 t2) of the sorted runs. --table also prints the
Markdown table that docs/performance.md quotes.
"""
import argparse
import json
import re
import statistics
from collections import defaultdict

NAME = re.compile(r"^Scaling/n=(\d+)/sort=(\d)/threads:(\d+)")


def medians(path):
    """(n, sort, threads) -> median ns per particle-step over repetitions."""
    with open(path) as f:
        runs = json.load(f)["benchmarks"]
    seen = defaultdict(list)
    for b in runs:
        if b.get("run_type") != "iteration":
            continue  # aggregates are recomputed here, from the repetitions
        m = NAME.match(b["name"])
        if not m:
            continue
        n, sort, threads = int(m.group(1)), int(m.group(2)), int(m.group(3))
        rate = b.get("particle_steps_per_s")
        if rate:
            seen[(n, sort, threads)].append(1e9 / rate)
    return {k: statistics.median(v) for k, v in seen.items()}


def table(med):
    ns = sorted({k[0] for k in med})
    lines = ["| N | 1 thread, sorted | 2 threads, sorted | 2-thread efficiency | 1 thread, scene order | 2 threads, scene order |",
             "|---|---|---|---|---|---|"]
    for n in ns:
        def cell(sort, t):
            v = med.get((n, sort, t))
            return f"{v:.1f}" if v else "-"
        t1, t2 = med.get((n, 1, 1)), med.get((n, 1, 2))
        eff = f"{t1 / (2 * t2):.0%}" if t1 and t2 else "-"
        lines.append(f"| {n:,} | {cell(1, 1)} | {cell(1, 2)} | {eff} | {cell(0, 1)} | {cell(0, 2)} |")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("json")
    ap.add_argument("--out", required=True)
    ap.add_argument("--table", action="store_true")
    a = ap.parse_args()
    med = medians(a.json)
    if not med:
        raise SystemExit(f"{a.json}: no Scaling/ benchmarks with particle_steps_per_s")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4))
    for sort, style in ((1, "-"), (0, ":")):
        for threads, color in ((1, "tab:blue"), (2, "tab:red")):
            pts = sorted((n, v) for (n, s, t), v in med.items() if s == sort and t == threads)
            if pts:
                ax.plot([p[0] for p in pts], [p[1] for p in pts], style, marker="o", color=color,
                        label=f"{threads} thread{'s' if threads > 1 else ''}, {'cell order' if sort else 'scene order'}")
    ax.set_xscale("log")
    ax.set_xlabel("N")
    ax.set_ylabel("ns per particle-step (Heun, wall clock)")
    ax.set_title("alpha = 4, packing 0.905, tiled steady state")
    ax.legend(fontsize=8)
    ns = sorted({k[0] for k in med if k[1] == 1})
    eff = [(n, med[(n, 1, 1)] / (2 * med[(n, 1, 2)])) for n in ns if (n, 1, 1) in med and (n, 1, 2) in med]
    if eff:
        bx.plot([e[0] for e in eff], [e[1] for e in eff], marker="o", color="tab:purple")
    bx.axhline(0.9, color="grey", ls="--", lw=1)
    bx.set_xscale("log")
    bx.set_ylim(0, max([1.1] + [e[1] + 0.1 for e in eff]))
    bx.set_xlabel("N")
    bx.set_ylabel("2-thread efficiency t1 / (2 t2)")
    fig.tight_layout()
    fig.savefig(a.out, dpi=120)
    if a.table:
        print(table(med))


if __name__ == "__main__":
    main()
