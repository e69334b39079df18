#!/usr/bin/env python3
"""No single point of failure (issue 16), measured on a loopback cluster (deploy/scenario.sh).

Each scenario's config has a primary data server "ds", a standby "ds-2", the compositor "comp"
and a standby compositor "comp-2" besides the agents (bunny, 160x120, exact masks). Per run:

  takeover_ms   the takeover event (data_server_lost / compositor_lost, stats.json, wall clock of
                the node that took over) minus the action (deploy/chaos.sh's clock just before the
                signal); same machine, same clock
  back_ms       from the takeover until every node that came back had reconnected (data server)
  pause_ms      the longest gap between two frames written in a row (written_wall_ns)
  interval_ms   the median gap, for scale
  lost          frames planned but missing from stats.json, plus frames written twice
  mismatched    pixels differing from the single-node reference, all frames
  takeover2_ms  kill-data-server-twice: the second takeover (ds-3) after the second kill (of ds-2)
  fetch_ms      kill-data-server-no-copy: the standby's fetch of the mesh (its log line)

Medians over --runs runs. The standby's cost while nothing fails: scenario standby-idle at two
frame counts; the sealed bytes ds-2 and comp-2 received (their "sealed links" log line), the
difference over the difference in frames: bytes per frame (keepalives of the longer run
included). 2 cores: the cluster's 8 processes share them.

  bench/failover/standby_bench.py [--runs 3] [--json FILE] [--scenarios a,b]
"""
import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCENARIOS = {  # name: (agents, frames)
    "kill-data-server": (4, 150),
    "freeze-data-server": (4, 250),
    "kill-data-server-and-agent": (4, 150),
    "kill-compositor": (4, 150),
    "kill-data-server-during-join": (3, 250),
    "kill-data-server-no-copy": (4, 150),
    "kill-data-server-twice": (4, 250),
    "kill-data-server-then-restart-agent": (4, 250),
}


def run(scenario, agents, frames):
    d = tempfile.mkdtemp(prefix="ecove-standby-")
    try:
        p = subprocess.run([os.path.join(ROOT, "deploy/scenario.sh"), scenario, d, str(agents), str(frames)],
                           capture_output=True, text=True, timeout=600)
        if p.returncode != 0:
            raise RuntimeError(f"{scenario}: exit {p.returncode}\n{p.stdout[-2000:]}{p.stderr[-2000:]}")
        stats = json.load(open(os.path.join(d, "out", "stats.json")))
        actions = [l.split() for l in open(os.path.join(d, "logs", "chaos.log"))] if os.path.exists(
            os.path.join(d, "logs", "chaos.log")) else []
        logs = {}
        for f in os.listdir(os.path.join(d, "logs")):
            if f.endswith(".log"):
                logs[f[:-4]] = open(os.path.join(d, "logs", f), errors="replace").read()
        return stats, actions, logs
    finally:
        shutil.rmtree(d, ignore_errors=True)


def measure(stats, actions, frames, logs):
    fr = stats["frames"]
    numbers = [f["frame"] for f in fr]
    ts = [f["written_wall_ns"] for f in fr]
    gaps = [(b - a) / 1e6 for a, b in zip(ts, ts[1:])]
    out = {"pause_ms": max(gaps), "interval_ms": statistics.median(gaps),
           "lost": (frames - len(set(numbers))) + (len(numbers) - len(set(numbers))),
           "mismatched": sum(f.get("mismatched_pixels", 0) for f in fr)}
    ev = [e for e in stats["membership_events"] if e["event"] in ("data_server_lost", "compositor_lost")]
    if ev and actions:
        out["takeover_ms"] = (ev[0]["wall_ns"] - int(actions[0][3])) / 1e6
        if "nodes_back_ms" in ev[0]:
            out["back_ms"] = ev[0]["nodes_back_ms"]
    if len(ev) > 1 and len(actions) > 1 and actions[1][0] == "kill":  # kill-data-server-twice: the second takeover
        out["takeover2_ms"] = (ev[1]["wall_ns"] - int(actions[1][3])) / 1e6
    m = re.search(r"fetched \S+ from the primary data server \(([\d.]+) MB in ([\d.]+) s\)", logs.get("ds-2", ""))
    if m:  # kill-data-server-no-copy: the standby's fetch of the mesh
        out["fetch_ms"] = float(m.group(2)) * 1e3
    return out


def sealed_in(log):
    m = re.findall(r"sealed links: .*?; (\d+) bytes in, (\d+) out\)", log)
    return int(m[-1][0]) if m else None


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--json")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    a = ap.parse_args()
    rows, result = [], {"machine": os.uname().nodename, "cores": os.cpu_count(), "runs": a.runs, "scenarios": {}}
    for s in a.scenarios.split(","):
        agents, frames = SCENARIOS[s]
        per = []
        for i in range(a.runs):
            print(f"{s}: run {i + 1}/{a.runs}", file=sys.stderr, flush=True)
            stats, actions, logs = run(s, agents, frames)
            per.append(measure(stats, actions, frames, logs))
        med = {k: statistics.median([p[k] for p in per if k in p]) for k in per[0]}
        result["scenarios"][s] = {"runs": per, "median": med}
        rows.append((s, med))
    # Idle cost of the standbys: two lengths, the difference.
    idle = {}
    for frames in (100, 300):
        print(f"standby-idle: {frames} frames", file=sys.stderr, flush=True)
        stats, _, logs = run("standby-idle", 4, frames)
        idle[frames] = {n: sealed_in(logs.get(n, "")) for n in ("ds-2", "comp-2")}
        idle[frames]["fps"] = stats["summary"]["fps"]
    per_frame = {n: (idle[300][n] - idle[100][n]) / 200.0 for n in ("ds-2", "comp-2")}
    result["standby_idle"] = {"sealed_bytes_in": idle, "bytes_per_frame": per_frame}

    print(f"{'scenario':36} {'takeover ms':>11} {'back ms':>8} {'pause ms':>9} {'interval ms':>11} {'lost':>5} {'mismatched':>10}")
    for s, m in rows:
        f = lambda k, fmt: (fmt % m[k]) if k in m else "-"
        extra = "".join(f"  {k} {m[k]:.0f}" for k in ("takeover2_ms", "fetch_ms") if k in m)
        print(f"{s:36} {f('takeover_ms', '%.0f'):>11} {f('back_ms', '%.0f'):>8} {f('pause_ms', '%.0f'):>9} "
              f"{f('interval_ms', '%.1f'):>11} {f('lost', '%d'):>5} {f('mismatched', '%d'):>10}{extra}")
    print(f"standby cost while nothing fails: ds-2 {per_frame['ds-2']:.0f} B/frame, comp-2 {per_frame['comp-2']:.0f} B/frame "
          f"(sealed bytes in, 300 minus 100 frames; {idle[300]['fps']:.1f} fps)")
    if a.json:
        with open(a.json, "w") as out:
            json.dump(result, out, indent=2)
            out.write("\n")


if __name__ == "__main__":
    main()
