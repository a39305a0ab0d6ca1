#!/usr/bin/env python3
"""A short real-time run with extra monitors: what each process costs per wake-up, and the
monitors' delivery p99, to compare two ways of running the observers side by side.

    python3 scripts/observer_trial.py [--cablearm PATH] [--monitors 3] [--pairs 3] \\
        --a "" --b "--realtime 60"

Each trial is one `cablearm launch` of a 20 s arc (the tests' short arc), recorded, with the
extra monitors attached a second after it starts, `--headless`, each given the trial's
arguments. Trials A and B alternate `--pairs` times, so the machine's drift falls on both. For
each trial: from the kernel's scheduler statistics (`/proc/PID/task/*/schedstat`, threads
summed; the recorder's threads also apart) over 10 s from the run's 6th second, runs a second,
µs on a CPU and µs waiting per run; then the median over the monitors and the four pipeline
streams of each monitor's p99 (publish to receive, its summary), and all twelve. Needs what a
real-time launch needs (root); run it on a quiet machine and leave it alone meanwhile.
"""
import argparse
import glob
import json
import os
import shlex
import statistics
import subprocess
import tempfile
import time

ARC = """[[mission.segments]]
kind = "arc"
via_mm = [1999.726, 14.808, 14.808]
to_mm = [1998.904, 29.606, 29.606]
duration_s = 20
"""
PIPELINE = ("joint_target", "cable_command", "cable_state", "joint_estimate")


def sched(path_glob):
    """(ns on a CPU, ns waiting, runs) summed over the schedstat files matching `path_glob`."""
    total = [0, 0, 0]
    for f in glob.glob(path_glob):
        try:
            values = [int(x) for x in open(f).read().split()]
        except OSError:
            continue
        total = [t + v for t, v in zip(total, values)]
    return total


def children(pid):
    """The launched processes by role (the recorder is the `monitor` child)."""
    out = subprocess.run(
        ["ps", "-o", "pid=,args=", "--ppid", str(pid)], capture_output=True, text=True
    ).stdout
    roles = {}
    for line in out.splitlines():
        child, args = line.split(None, 1)
        role = args.split()[1]
        roles["recorder" if role == "monitor" else role] = int(child)
    return roles


def trial(cablearm, monitors, extra, work):
    """One run; prints its table and returns the median of the monitors' p99s (µs)."""
    run = f"trial-{os.getpid()}-{time.monotonic_ns()}"
    record = os.path.join(work, "run.mcap")
    arc = os.path.join(work, "arc.toml")
    launch = subprocess.Popen(
        [cablearm, "launch", "--run", run, "--record", record, "--scenario", arc],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    while not os.path.exists(record):
        time.sleep(0.02)
    time.sleep(1.0)
    summaries = [os.path.join(work, f"monitor{k}.json") for k in range(monitors)]
    attached = [
        subprocess.Popen(
            [cablearm, "monitor", "--run", run, "--headless", "--summary", s] + extra,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        for s in summaries
    ]
    time.sleep(5)
    procs = children(launch.pid)
    globs = {n: f"/proc/{p}/task/*/schedstat" for n, p in procs.items()}
    for k, m in enumerate(attached):
        globs[f"monitor {k + 1}"] = f"/proc/{m.pid}/task/*/schedstat"
    for f in glob.glob(f"/proc/{procs['recorder']}/task/*/schedstat"):
        tid = os.path.basename(os.path.dirname(f))
        name = open(os.path.join(os.path.dirname(f), "comm")).read().strip()
        globs[f"recorder thread {tid} ({name})"] = f
    before = {n: sched(g) for n, g in globs.items()}
    t0 = time.monotonic()
    time.sleep(10)
    seconds = time.monotonic() - t0
    after = {n: sched(g) for n, g in globs.items()}
    launch.wait()
    for m in attached:
        m.send_signal(2)
    for m in attached:
        m.wait()
    for name in sorted(globs):
        cpu, wait, runs = (a - b for a, b in zip(after[name], before[name]))
        per = max(runs, 1) * 1e3
        print(
            f"  {name:34s} {runs / seconds:6.0f} runs/s  {cpu / per:6.1f} µs on CPU  "
            f"{wait / per:6.1f} µs waiting per run  {cpu / seconds / 1e7:5.2f} % of a core"
        )
    p99 = []
    for s in summaries:
        streams = json.load(open(s))["streams"]
        for topic, v in streams.items():
            if topic.rsplit("/", 1)[-1] in PIPELINE and v.get("latency_us"):
                p99.append(v["latency_us"]["p99"])
    median = statistics.median(p99)
    print(f"  monitors' p99, µs: {sorted(round(x) for x in p99)}, median {median:.1f}")
    return median


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cablearm", default="target/release/cablearm")
    ap.add_argument("--monitors", type=int, default=3)
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--a", default="", help="trial A's extra monitor arguments")
    ap.add_argument("--b", default="", help="trial B's extra monitor arguments")
    args = ap.parse_args()
    medians = {"A": [], "B": []}
    with tempfile.TemporaryDirectory(prefix="cablearm-trial-") as work:
        with open(os.path.join(work, "arc.toml"), "w") as f:
            f.write(ARC)
        for pair in range(args.pairs):
            for which, extra in (("A", args.a), ("B", args.b)):
                load = open("/proc/loadavg").read().split()[0]
                print(f"{which} {pair + 1} (monitor args {extra!r}; load average {load}):")
                medians[which].append(trial(args.cablearm, args.monitors, shlex.split(extra), work))
    for which in ("A", "B"):
        print(f"{which}: medians of the monitors' p99, µs: {[round(m, 1) for m in medians[which]]}")


if __name__ == "__main__":
    main()
