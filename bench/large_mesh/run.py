#!/usr/bin/python3
"""Large meshes (issue 26): every stage until the first frame, the frame time and the peak RSS of
`ecove cluster` on the dragon and on copies of it made 4^L times larger by Loop subdivision.

    bench/large_mesh/run.py [--meshes dragon,x4,x16] [--ecove BIN] [--baseline BIN2] [--agents 4]
                            [--frames 6] [--size 1024x768] [--runs 1] [--cache data/large] [--frame-timeout S]
                            [--json FILE] [--plot FILE.png]

dragon-xN.ply is made once into --cache by build/bench/large_mesh/ecove_make_large_mesh (deploy/
build.sh --bench) and checked by its SHA-256 against the digest file written beside it; it is
never committed. --baseline runs a second ecove binary on the same meshes, alternating with the
first, for figures side by side; --baseline-args gives its runs more options (the same binary
with "--lod off": the level of detail's figures in docs/lod.md). Stages come from the data server's log lines, timed as they
arrive: load, partition, normals and closure, CAMP's plan, mask proxies (builds that print
them), scene parts, distribution (from the parts until the ring is ready: transfer and the agents'
setup), first frame (ring ready to the first frame written), then the median frame interval.
The log-log plot (gnuplot) has the time to the first frame against faces.

--nodes runs one process per node instead (deploy/cluster.sh: the data server with the compositor,
and each agent, on loopback, ports from the tests' one allocator, deploy/port-block.sh): the same
stages from the data server's log, timed as its lines appear, and the peak RSS of each role (the
data server's, and the largest agent's), read from /proc while the nodes run. Each run's folder
gets rss.tsv (every node's RSS over time) and ds-log.tsv (the data server's lines, timed).

--reference has the compositor render the whole mesh as well (its memory and time count in the
figures then) and adds each run's median and largest count of mismatched pixels in a frame.

--paraview runs ParaView 5.11's pvbatch beside ecove on every mesh (paraview_frames.py, on 1 and 2
MPI ranks, one llvmpipe thread a rank, under an Xvfb of its own: Debian's ParaView draws through X):
the time from launch to the data loaded and to the first frame, the median frame and the ranks'
peak RSS, and the ratio of ecove's first frame to ParaView's on one rank (issue 26: at most 1.5 at
x16). It needs `apt-get install paraview python3-paraview openmpi-bin xvfb`.

--both runs every binary both ways, one process and one process per node, alternating, and prints
the ratio of their times to the ring ready (issue 26 asks at most 1.5 at x16).
"""
import argparse
import hashlib
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
LEVELS = {"x4": 1, "x16": 2, "x64": 3}


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 22), b""):
            h.update(block)
    return h.hexdigest()


def mesh_dir():
    d = os.environ.get("ECOVE_MESH_DIR") or os.path.join(ROOT, "..", "shared", "meshes")
    return d if os.path.isdir(d) else os.path.join(ROOT, "data", "meshes")


def ensure_mesh(name, cache, maker):
    """The path of mesh `name` (dragon, x4, x16, x64), made into `cache` when missing or damaged."""
    dragon = os.path.join(mesh_dir(), "dragon.ply")
    if name == "dragon":
        return dragon
    path = os.path.join(cache, f"dragon-{name}.ply")
    digest_file = path + ".sha256"
    source = sha256(dragon)
    if os.path.exists(path) and os.path.exists(digest_file):
        want = open(digest_file).read().split()
        if len(want) == 2 and want[1] == source and sha256(path) == want[0]:
            return path
        print(f"{path}: not the file its digest names (or made from another dragon): made again", file=sys.stderr)
    os.makedirs(cache, exist_ok=True)
    print(f"making {path} ({LEVELS[name]} rounds of Loop subdivision)", file=sys.stderr, flush=True)
    subprocess.run([maker, dragon, path, "--levels", str(LEVELS[name])], check=True)
    with open(digest_file + ".tmp", "w") as f:
        f.write(f"{sha256(path)} {source}\n")
    os.replace(digest_file + ".tmp", digest_file)
    return path


def line_at(seen, pattern, where):
    """(seconds, match) of the first line of `seen` matching `pattern`; `where` names the log."""
    for t, line in seen:
        m = re.search(pattern, line)
        if m:
            return t, m
    raise RuntimeError(f"no line matching {pattern!r} in {where}")


def stages_of(seen, where, run_dir):
    """The stages in ms from the data server's lines `seen` ((seconds since start, line)), and the
    median frame interval from run_dir/stats.json."""
    _, m = line_at(seen, r"fragments \(load (\d+) ms, partition (\d+) ms(?:, normals and closure (\d+) ms)?\)", where)
    r = {"load": int(m.group(1)), "partition": int(m.group(2)),
         "normals_closure": int(m.group(3)) if m.group(3) else None}
    t_plan, m = line_at(seen, r"owner sets planned in (\d+) ms, (?:mask proxies in (\d+) ms, )?scene parts built in (\d+) ms",
                        where)
    r["camp_plan"] = int(m.group(1))
    r["mask_proxies"] = int(m.group(2)) if m.group(2) else None
    r["scene_parts"] = int(m.group(3))
    t_ready, _ = line_at(seen, r"cluster ready", where)
    t_first, _ = line_at(seen, r"^frame 1/", where)
    r["distribution"] = round(1000 * (t_ready - t_plan))
    r["ready_to_first_frame"] = round(1000 * (t_first - t_ready))
    r["to_first_frame"] = round(1000 * t_first)
    r["to_ring_ready"] = round(1000 * t_ready)
    with open(os.path.join(run_dir, "stats.json")) as f:
        stats = json.load(f)
    r["frame_interval"] = stats["summary"]["median_ms"]["frame_interval"]
    wrong = [f["mismatched_pixels"] for f in stats["frames"] if "mismatched_pixels" in f]
    r["mismatched_px_median"] = statistics.median(wrong) if wrong else None  # --reference only
    r["mismatched_px_max"] = max(wrong) if wrong else None
    return r


def run_once(ecove, mesh, args, out, extra=()):
    """One `ecove cluster` run (with the options `extra` too): its stages in ms, frame interval, peak RSS in MB."""
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out)
    w, h = args.size.split("x")
    cmd = ["/usr/bin/time", "-f", "peak_rss_kb %M", ecove, "cluster", "--mesh", mesh, "--agents", str(args.agents),
           "--frames", str(args.frames), "--masks", "complement", "--width", w, "--height", h, "--no-png",
           "--out", os.path.join(out, "run")] + ([] if args.reference else ["--no-reference"]) + list(extra)
    if args.frame_timeout:  # a frame of x64 on two cores takes longer than the default 10 s
        config = os.path.join(out, "bench.toml")
        with open(config, "w") as f:
            f.write(f"[runtime]\nframe_timeout = {args.frame_timeout}\n")
        cmd += ["--config", config]
    t0 = time.time()
    seen = []  # (seconds since start, line)
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, errors="replace")
    with open(os.path.join(out, "log"), "w") as log:
        for line in p.stdout:
            seen.append((time.time() - t0, line.rstrip("\n")))
            log.write(f"{seen[-1][0]:9.3f} {line}")
            log.flush()  # a run stopped by hand (x64 takes minutes) keeps its log
            if "owner-set proxies built" in line or line.startswith("frame 1/") or "cluster ready" in line:
                print(f"    {seen[-1][0]:7.1f} s  {line.strip()}", file=sys.stderr, flush=True)
    rc = p.wait()
    if rc != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {rc}; see {out}/log")

    r = stages_of(seen, os.path.join(out, "log"), os.path.join(out, "run"))
    r["peak_rss_mb"] = int(line_at(seen, r"^peak_rss_kb (\d+)", os.path.join(out, "log"))[1].group(1)) / 1024
    return r


def run_nodes(ecove, mesh, args, out):
    """One run of one process per node (deploy/cluster.sh): its stages in ms, frame interval, and
    the peak RSS in MB of the data server's process and of the largest agent's."""
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out)
    w, h = args.size.split("x")
    logs = os.path.join(out, "logs")
    template = os.path.join(out, "cluster.toml.in")
    with open(template, "w") as f:
        f.write(f'[scene]\nmesh = "{os.path.abspath(mesh)}"\nmasks = "complement"\n'
                f"[render]\nwidth = {w}\nheight = {h}\nframes = {args.frames}\n"
                f'[output]\ndir = "{os.path.join(out, "run")}"\npng = false\nreference = {str(args.reference).lower()}\n'
                f'[runtime]\nkey_file = "{os.path.join(out, "cluster.key")}"\n')
        if args.frame_timeout:
            f.write(f"frame_timeout = {args.frame_timeout}\n")
        f.write('[[node]]\nname = "ds"\nroles = ["data-server", "compositor"]\nport = @P0@\n')
        for a in range(1, args.agents + 1):
            f.write(f'[[node]]\nname = "agent-{a}"\nroles = ["agent"]\nport = @P{a}@\n')
    config = os.path.join(out, "cluster.toml")
    # Ports: a block of the tests' allocator, held while the shell (and so the cluster) runs.
    script = (f'source "{ROOT}/deploy/port-block.sh" && port_block base && cp "{template}" "{config}" && '
              f'for k in $(seq 0 {args.agents}); do sed -i "s/@P$k@/$((base + k))/" "{config}"; done && '
              f'ECOVE="{ecove}" ECOVE_LOG_DIR="{logs}" "{ROOT}/deploy/cluster.sh" "{config}"')
    seen = []  # (seconds since start, line) of the data server's log
    peaks = {}  # node name -> peak RSS in kB (VmHWM), last read while it ran
    trace = []  # (seconds since start, node name, RSS in kB): written to rss.tsv, to see where peaks come
    done = threading.Event()

    def watch():
        pos = 0
        partial = ""
        while True:
            finished = done.is_set()
            try:
                with open(os.path.join(logs, "ds.log"), errors="replace") as f:
                    f.seek(pos)
                    chunk = f.read()
                    pos = f.tell()
            except FileNotFoundError:
                chunk = ""
            now = time.time() - t0
            partial += chunk
            *lines, partial = partial.split("\n")
            seen.extend((now, line) for line in lines)
            try:
                with open(os.path.join(logs, "pids")) as f:
                    for row in f:
                        name, _host, pid = row.split()
                        try:
                            with open(f"/proc/{pid}/status") as st:
                                for line in st:
                                    if line.startswith("VmHWM:"):
                                        peaks[name] = max(peaks.get(name, 0), int(line.split()[1]))
                                    elif line.startswith("VmRSS:"):
                                        trace.append((now, name, int(line.split()[1])))
                        except (FileNotFoundError, ProcessLookupError):
                            pass
            except FileNotFoundError:
                pass
            if finished:
                return
            time.sleep(0.02)

    t0 = time.time()
    watcher = threading.Thread(target=watch)
    watcher.start()
    with open(os.path.join(out, "cluster.out"), "w") as log:
        p = subprocess.run(["bash", "-c", script], stdout=log, stderr=subprocess.STDOUT)
    done.set()
    watcher.join()
    if p.returncode != 0:
        raise RuntimeError(f"deploy/cluster.sh exited {p.returncode}; see {out}/cluster.out and {logs}")

    with open(os.path.join(out, "rss.tsv"), "w") as f:
        f.write("seconds\tnode\trss_mb\n")
        f.writelines(f"{t:.2f}\t{name}\t{kb / 1024:.0f}\n" for t, name, kb in trace)
    with open(os.path.join(out, "ds-log.tsv"), "w") as f:
        f.writelines(f"{t:.2f}\t{line}\n" for t, line in seen)
    r = stages_of(seen, os.path.join(logs, "ds.log"), os.path.join(out, "run"))
    r["peak_rss_mb"] = peaks.get("ds", 0) / 1024
    r["agent_peak_rss_mb"] = max([v for k, v in peaks.items() if k != "ds"] or [0]) / 1024
    return r


def start_xvfb():
    """An Xvfb on a free display (ParaView's Debian build draws through X, not EGL): (process, ":N")."""
    for n in range(57, 100):
        if not os.path.exists(f"/tmp/.X{n}-lock"):
            x = subprocess.Popen(["Xvfb", f":{n}", "-screen", "0", "1280x1024x24", "-nolisten", "tcp"],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            for _ in range(50):
                if os.path.exists(f"/tmp/.X11-unix/X{n}"):
                    return x, f":{n}"
                time.sleep(0.1)
            x.kill()
    raise RuntimeError("no display free for Xvfb in :57..:99")


def run_paraview(mesh, ranks, args, display, out):
    """ParaView's pvbatch on `ranks` MPI ranks, one llvmpipe thread each (paraview_frames.py): the
    seconds from launch to the data loaded and to the first frame, the median later frame, and the
    peak RSS of its ranks together (VmHWM, read from /proc while they run)."""
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out)
    w, h = args.size.split("x")
    env = dict(os.environ, DISPLAY=display, LP_NUM_THREADS="1", OMPI_ALLOW_RUN_AS_ROOT="1",
               OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    cmd = ["mpiexec", "-np", str(ranks), "--oversubscribe", "--bind-to", "none", "--mca", "btl", "self,vader",
           "pvbatch", "--force-offscreen-rendering", "--disable-xdisplay-test", os.path.join(HERE, "paraview_frames.py"),
           mesh, str(args.frames), w, h]
    t0 = time.time()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, errors="replace", env=env)
    peaks = {}
    done = threading.Event()

    def watch():
        while not done.is_set():
            for pid in os.listdir("/proc"):
                try:
                    with open(f"/proc/{pid}/comm") as f:
                        if f.read().strip() != "pvbatch":
                            continue
                    with open(f"/proc/{pid}/status") as f:
                        for line in f:
                            if line.startswith("VmHWM:"):
                                peaks[pid] = max(peaks.get(pid, 0), int(line.split()[1]))
                except (FileNotFoundError, ProcessLookupError, NotADirectoryError, ValueError):
                    pass
            time.sleep(0.1)

    watcher = threading.Thread(target=watch)
    watcher.start()
    r = {"loaded": None, "to_first_frame": None, "frame_interval": None}
    frames = []
    with open(os.path.join(out, "log"), "w") as log:
        for line in p.stdout:
            now = time.time() - t0
            log.write(f"{now:9.3f} {line}")
            if line.startswith("loaded "):
                r["loaded"] = round(1000 * now)
            elif line.startswith("first frame "):
                r["to_first_frame"] = round(1000 * now)
            elif line.startswith("frame "):
                frames.append(float(line.split()[1]))
    rc = p.wait()
    done.set()
    watcher.join()
    if rc != 0 or r["to_first_frame"] is None:
        raise RuntimeError(f"pvbatch on {ranks} ranks exited {rc}; see {out}/log")
    r["frame_interval"] = statistics.median(frames) if frames else None
    r["peak_rss_mb"] = sum(peaks.values()) / 1024
    return r


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--meshes", default="dragon,x4,x16")
    ap.add_argument("--ecove", default=os.path.join(ROOT, "build", "src", "app", "ecove"))
    ap.add_argument("--baseline", help="a second ecove binary, run alternately on the same meshes")
    ap.add_argument("--baseline-args", default="",
                    help="more `ecove cluster` options for the baseline's runs, one process only (e.g. \"--lod off\" "
                         "with --baseline the same binary)")
    ap.add_argument("--maker", default=os.path.join(ROOT, "build", "bench", "large_mesh", "ecove_make_large_mesh"))
    ap.add_argument("--agents", type=int, default=4)
    ap.add_argument("--frames", type=int, default=6)
    ap.add_argument("--size", default="1024x768")
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--frame-timeout", type=float, help="runtime.frame_timeout in seconds (default: the config's 10)")
    ap.add_argument("--cache", default=os.path.join(ROOT, "data", "large"))
    ap.add_argument("--out", default="/tmp/ecove-large-bench")
    ap.add_argument("--nodes", action="store_true", help="one process per node (deploy/cluster.sh) instead of one in all")
    ap.add_argument("--both", action="store_true", help="one process and one process per node, alternating")
    ap.add_argument("--paraview", action="store_true",
                    help="ParaView's pvbatch too, on 1 and 2 ranks, on every mesh, alternating with ecove")
    ap.add_argument("--reference", action="store_true",
                    help="the compositor renders the whole mesh too, and each frame's mismatched pixels are reported")
    ap.add_argument("--json")
    ap.add_argument("--plot")
    args = ap.parse_args()
    programs = {"ecove": args.ecove}
    if args.baseline:
        programs["baseline"] = args.baseline
    if args.baseline_args and (not args.baseline or args.nodes or args.both):
        sys.exit("large_mesh: --baseline-args needs --baseline, and one process (not --nodes or --both)")
    # label -> (binary, one process per node?)
    modes = [False, True] if args.both else [args.nodes]
    binaries = {}
    for label, binary in programs.items():
        for nodes in modes:
            binaries[f"{label}/{'nodes' if nodes else 'one'}" if args.both else label] = (binary, nodes)
    results = []
    peer = []  # ParaView's runs
    xvfb = start_xvfb() if args.paraview else None
    for name in args.meshes.split(","):
        mesh = ensure_mesh(name, args.cache, args.maker)
        for run in range(args.runs):
            for ranks in ([1, 2] if args.paraview else []):
                print(f"{name}, ParaView on {ranks} rank(s), run {run + 1} of {args.runs}", file=sys.stderr, flush=True)
                r = run_paraview(mesh, ranks, args, xvfb[1], os.path.join(args.out, f"{name}-paraview-{ranks}-{run}"))
                r.update({"mesh": name, "ranks": ranks, "run": run})
                peer.append(r)
            for label, (binary, nodes) in binaries.items():
                print(f"{name}, {label}, run {run + 1} of {args.runs}", file=sys.stderr, flush=True)
                where = os.path.join(args.out, f"{name}-{label.replace('/', '-')}-{run}")
                extra = args.baseline_args.split() if label == "baseline" else []
                r = run_nodes(binary, mesh, args, where) if nodes else run_once(binary, mesh, args, where, extra)
                r.update({"mesh": name, "binary": label, "run": run})
                results.append(r)
    stages = ["load", "partition", "normals_closure", "camp_plan", "mask_proxies", "scene_parts", "distribution",
              "ready_to_first_frame", "to_ring_ready", "to_first_frame", "frame_interval", "peak_rss_mb"]
    if args.nodes or args.both:
        stages.append("agent_peak_rss_mb")
    if args.reference:
        stages += ["mismatched_px_median", "mismatched_px_max"]
    width = {s: max(len(s), 7) + 2 for s in stages}  # a column per stage, wide enough for its name
    lw = max(10, max(len(b) for b in binaries) + 2)
    print(f"\n{'mesh':<8}{'binary':<{lw}}" + "".join(f"{s:>{width[s]}}" for s in stages))
    summary = []
    for name in args.meshes.split(","):
        for label in binaries:
            rows = [r for r in results if r["mesh"] == name and r["binary"] == label]
            med = {s: (statistics.median([r[s] for r in rows]) if all(r.get(s) is not None for r in rows) else None) for s in stages}
            med.update({"mesh": name, "binary": label})
            summary.append(med)
            print(f"{name:<8}{label:<{lw}}" + "".join(f"{'-' if med[s] is None else f'{med[s]:.0f}':>{width[s]}}" for s in stages))
    print("(ms, but peak RSS in MB; medians of", args.runs, "runs;",
          "one process per node: peak_rss_mb is the data server's with the compositor)" if args.nodes or args.both
          else "one process)")
    if xvfb:
        xvfb[0].kill()
        print(f"\n{'mesh':<8}{'ParaView':<12}{'loaded':>9}{'to_first_frame':>16}{'frame_interval':>16}{'peak_rss_mb':>13}")
        for name in args.meshes.split(","):
            for ranks in (1, 2):
                rows = [r for r in peer if r["mesh"] == name and r["ranks"] == ranks]
                med = {k: statistics.median([r[k] for r in rows]) for k in ("loaded", "to_first_frame", "frame_interval",
                                                                            "peak_rss_mb")}
                med.update({"mesh": name, "ranks": ranks})
                summary.append(med)
                print(f"{name:<8}{f'{ranks} rank(s)':<12}{med['loaded']:>9.0f}{med['to_first_frame']:>16.0f}"
                      f"{med['frame_interval']:>16.0f}{med['peak_rss_mb']:>13.0f}")
                one = next((m for m in summary if m["mesh"] == name and m.get("binary") in ("ecove", "ecove/one")), None)
                if ranks == 1 and one:
                    print(f"{name}: ecove's first frame / ParaView's on one rank = "
                          f"{one['to_first_frame'] / med['to_first_frame']:.2f} (issue 26 asks at most 1.5 at x16)")
        print("(ParaView: ms, from launch; one llvmpipe thread a rank; peak RSS of all ranks together)")
    if args.both:
        for name in args.meshes.split(","):
            for label in programs:
                one = next(m for m in summary if m["mesh"] == name and m.get("binary") == f"{label}/one")
                many = next(m for m in summary if m["mesh"] == name and m.get("binary") == f"{label}/nodes")
                if one["to_ring_ready"] and many["to_ring_ready"]:
                    print(f"{name}, {label}: ring ready one process per node / one process = "
                          f"{many['to_ring_ready'] / one['to_ring_ready']:.2f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"agents": args.agents, "size": args.size, "frames": args.frames, "nodes": args.nodes, "both": args.both,
                       "runs": results, "paraview_runs": peer, "medians": summary}, f, indent=2)
        print(f"wrote {args.json}")
    if args.plot and shutil.which("gnuplot"):
        faces = {"dragon": 871414, "x4": 3485656, "x16": 13942624, "x64": 55770496}
        dat = args.plot + ".dat"
        series = [(label, lambda m, label=label: m.get("binary") == label) for label in binaries]
        if args.paraview:
            series += [(f"ParaView, {n} rank{'s' if n > 1 else ''}", lambda m, n=n: m.get("ranks") == n) for n in (1, 2)]
        with open(dat, "w") as f:
            for label, chosen in series:
                f.write(f"# {label}\n")
                for m in summary:
                    if chosen(m):
                        f.write(f"{faces[m['mesh']]} {m['to_first_frame'] / 1000:.3f}\n")
                f.write("\n\n")
        plots = ", ".join(f"'{dat}' index {i} with linespoints title '{label}'" for i, (label, _) in enumerate(series))
        subprocess.run(["gnuplot", "-e", f"set terminal pngcairo size 800,560; set output '{args.plot}'; set logscale xy; "
                        f"set xlabel 'faces'; set ylabel 'seconds to the first frame'; set grid; set key top left; "
                        f"set title 'ecove cluster, {args.agents} agents, complement masks, {args.size}'; plot {plots}"],
                       check=True)
        print(f"wrote {args.plot}")


if __name__ == "__main__":
    main()
