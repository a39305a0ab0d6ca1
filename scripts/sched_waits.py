#!/usr/bin/env python3
"""What ran while the monitors waited for a core, from a `perf sched` trace.

Record a real-time launch with three extra monitors, then read the trace back:

    perf sched record -a -o sched.data -- sleep 8
    perf sched timehist -i sched.data > timehist.txt
    python3 scripts/sched_waits.py timehist.txt PID=recorder PID=decoupler PID=monitor-1 ...

Every process of a run is named `cablearm`, so each PID=ROLE names one by its process id; a
role that starts with "monitor" is waited for. A thread called `mcap-writer` is shown as its
process's role with "/writer" after it.

For each wake-up of a monitor, its wait is the time from its wake-up to its start on a core
(timehist's "sch delay"). For the worst 1 % of those waits and for a sample of 3,000 of them,
the table gives what every task did on either core meanwhile, as a share of both cores' time
over the waits; "<idle>" is a core with nothing to run.
"""
import bisect
import collections
import random
import re
import sys

TASK = re.compile(r"^(.*)\[(\d+)(?:/(\d+))?\]$")


def read_runs(path, roles):
    """Per CPU the (start, end, who) of every stretch a task ran, sorted; the monitors' waits
    as (start of the wait, end of the wait), s."""
    runs = collections.defaultdict(list)
    waits = []
    with open(path) as f:
        for line in f:
            fields = line.split()
            if len(fields) < 6 or not re.match(r"^\d+\.\d+$", fields[0]):
                continue
            try:
                end = float(fields[0])
                cpu = int(fields[1].strip("[]"))
                delay_ms, run_ms = float(fields[-2]), float(fields[-1])
            except ValueError:
                continue
            name = " ".join(fields[2:-3])
            m = TASK.match(name)
            comm, pid = (m.group(1), int(m.group(3) or m.group(2))) if m else (name, None)
            who = roles.get(pid, comm)
            if pid in roles and comm.startswith("mcap-writer"):
                who += "/writer"
            start = end - run_ms / 1e3
            runs[cpu].append((start, end, who))
            if who.startswith("monitor"):
                waits.append((start - delay_ms / 1e3, start))
    for cpu in runs:
        runs[cpu].sort(key=lambda r: r[1])
    return runs, waits


def occupancy(runs, waits):
    """The µs each task ran on any core during `waits`, and the waits' total µs."""
    ends = {cpu: [r[1] for r in lst] for cpu, lst in runs.items()}
    seen = collections.Counter()
    for a, b in waits:
        for cpu, lst in runs.items():
            i = bisect.bisect_right(ends[cpu], a)
            while i < len(lst) and lst[i][0] < b:
                s, e, who = lst[i]
                seen[who] += (min(e, b) - max(s, a)) * 1e6
                i += 1
    return seen, sum(b - a for a, b in waits) * 1e6


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    roles = {}
    for arg in sys.argv[2:]:
        pid, _, role = arg.partition("=")
        roles[int(pid)] = role
    runs, waits = read_runs(sys.argv[1], roles)
    if not waits:
        sys.exit("no monitor wake-ups in the trace: is a role named monitor…?")
    waits.sort(key=lambda w: w[0] - w[1])
    worst = waits[: max(1, len(waits) // 100)]
    random.seed(1)
    sample = random.sample(waits, min(len(waits), 3000))
    print(f"{len(waits)} monitor wake-ups; the worst 1 %: {len(worst)}, "
          f"from {(worst[-1][1] - worst[-1][0]) * 1e6:.0f} µs\n")
    (w, wt), (t, tt) = occupancy(runs, worst), occupancy(runs, sample)
    cores = max(1, len(runs))
    print(f"| running while a monitor waited | the worst 1 % | a sample of {len(sample)} |")
    print("|---|---|---|")
    for who in sorted(set(w) | set(t), key=lambda k: -w[k]):
        print(f"| {who} | {100 * w[who] / wt / cores:.1f} % | {100 * t[who] / tt / cores:.1f} % |")


if __name__ == "__main__":
    main()
