#!/usr/bin/env python3
"""Summarises criterion results as a Markdown table: median and percentiles per benchmark.

Criterion keeps, per benchmark, the samples of its last run in
target/criterion/<name>/new/sample.json (iteration counts and total times in ns). Each sample's
time per iteration is one observation; the table gives their median, p10 and p90.

usage: python3 scripts/bench_report.py [TARGET_DIR] [--baseline NAME]
(criterion writes a "/" in a benchmark name as "_")
"""
import json
import statistics
import sys
from pathlib import Path


def quantile(values, q):
    values = sorted(values)
    pos = q * (len(values) - 1)
    lo = int(pos)
    hi = min(lo + 1, len(values) - 1)
    return values[lo] + (values[hi] - values[lo]) * (pos - lo)


def fmt(ns):
    if ns < 1e3:
        return f"{ns:.1f} ns"
    if ns < 1e6:
        return f"{ns / 1e3:.3f} µs"
    return f"{ns / 1e6:.3f} ms"


def main(argv):
    args = [a for a in argv if not a.startswith("--")]
    baseline = None
    if "--baseline" in argv:
        baseline = argv[argv.index("--baseline") + 1]
        args.remove(baseline)
    root = Path(args[0] if args else "target") / "criterion"
    rows = {}
    for sample in sorted(root.glob("**/new/sample.json")):
        name = str(sample.parent.parent.relative_to(root))
        data = json.loads(sample.read_text())
        per_iter = [t / n for t, n in zip(data["times"], data["iters"])]
        rows[name] = (quantile(per_iter, 0.1), statistics.median(per_iter), quantile(per_iter, 0.9))
    if not rows:
        sys.exit(f"no criterion results under {root}: run cargo bench first")
    base = rows.get(baseline)[1] if baseline in rows else None
    head = "| benchmark | median | p10 | p90 |"
    rule = "|---|---:|---:|---:|"
    if base:
        head += f" median / {baseline} |"
        rule += "---:|"
    print(head)
    print(rule)
    for name, (p10, med, p90) in rows.items():
        line = f"| {name} | {fmt(med)} | {fmt(p10)} | {fmt(p90)} |"
        if base:
            line += f" {med / base:.2f} |"
        print(line)


if __name__ == "__main__":
    main(sys.argv[1:])
