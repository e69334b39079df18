#!/usr/bin/env python3
"""Speed against accuracy for each knob that trades them (issue 12): one curve per knob.

For each value, `ecove render` runs P agents, each alone on one llvmpipe thread (LP_NUM_THREADS=1,
one node with one core), and reports per node: render time (draw + readback, slowest agent),
sub-image bytes, memory held (own + packed buddy set + masks, share of the whole mesh), and the
pixels that differ from the single-node reference (share and worst PSNR). With cull = back the
error is also taken against the mesh drawn whole (what an open mesh loses through its holes).

    bench/knobs/run.py [--meshes bunny.ply,dragon.ply] [--agents 4] [--frames 6] [--knobs budget,error,cull,tolerance,schema]
        [--json docs/knobs.json]
    bench/knobs/plot.sh docs/knobs.json docs/     # one PNG per knob

About 15 minutes for the defaults.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from ecove_bench import ECOVE, PIN, mesh_path  # noqa: E402

# knob -> (ecove render option, values, other options the sweep needs)
KNOBS = {
    "budget": ("--mask-budget", ["0.01", "0.02", "0.05", "0.1", "0.2", "0.5", "1"], []),
    # pixels at the run's resolution (scene.mask_error); simplified even where the mesh is small
    "error": ("--mask-error", ["0.125", "0.25", "0.5", "1", "2", "4", "8", "16"], ["--mask-exact-faces", "0"]),
    "simplifier": ("--mask-simplifier", ["meshopt", "openmesh"], []),
    "cull": ("--cull", ["none", "back"], []),
    "tolerance": ("--mask-tolerance", ["0", "0.002", "0.005", "0.01", "0.02"], ["--masks", "flattened"]),
    "schema": ("--schema", ["gaea-2", "gaea-3", "gaea-4", "gaea-6", "gaea-8"], []),
    "index_order": ("--index-order", ["none", "cache"], []),
    "depth_cull": ("--depth-cull", ["off", "on"], []),
}


def one_run(args, mesh, options):
    with tempfile.TemporaryDirectory() as out:
        cmd = [args.ecove, "render", mesh_path(mesh, "knobs"), "--agents", str(args.agents), "--frames", str(args.frames),
               "--width", str(args.width), "--height", str(args.height), "--no-png", "-o", out] + options
        p = subprocess.run(PIN + cmd, env=dict(os.environ, LP_NUM_THREADS="1"), capture_output=True, text=True)
        if p.returncode != 0:
            sys.exit(f"knobs: {' '.join(cmd)} failed:\n{p.stderr}")
        with open(os.path.join(out, "timings.json")) as f:
            doc = json.load(f)
    frames = doc["frames"][1:] if len(doc["frames"]) > 2 else doc["frames"]  # frame 0 compiles shaders
    psnr = lambda v: v if isinstance(v, (int, float)) else float("inf")
    row = {
        "render_ms": statistics.median(max(a["draw_ms"] + a["readback_ms"] for a in f["agents"]) for f in frames),
        "bytes": statistics.median(f["bytes"] for f in frames),
        "holds": max(n["share_of_whole_mesh"] for n in doc["nodes"]),
        "mask_to_own": max(n["mask_to_own"] for n in doc["nodes"]),
        "wrong_share": statistics.mean(f["mismatched_share"] for f in frames),
        "wrong_share_max": max(f["mismatched_share"] for f in frames),
        "holes": statistics.median(f["holes"] for f in frames),  # pixels no agent shaded (jigsaw_counts)
        "psnr_min": min(psnr(f["psnr_db"]) for f in frames),
        "fragments": doc["fragments"],
        "cull": doc["cull"],
    }
    un = [f["against_unculled"] for f in frames if f.get("against_unculled")]
    if un:
        row["wrong_share_vs_unculled"] = statistics.mean(u["mismatched_share"] for u in un)
        row["psnr_min_vs_unculled"] = min(psnr(u["psnr_db"]) for u in un)
    shown = ["build/src/app/ecove", "render", mesh] + [("OUT" if c == out else c) for c in cmd[3:]]
    return row, "taskset -c 0 env LP_NUM_THREADS=1 " + " ".join(shown)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--meshes", default="bunny.ply,dragon.ply")
    ap.add_argument("--agents", type=int, default=4)
    ap.add_argument("--frames", type=int, default=6)
    ap.add_argument("--width", type=int, default=1024)
    ap.add_argument("--height", type=int, default=768)
    ap.add_argument("--knobs", default="budget,error,simplifier,cull,tolerance,schema,index_order,depth_cull")
    ap.add_argument("--json")
    ap.add_argument("--ecove", default=ECOVE)
    args = ap.parse_args()
    out = []
    head = f"{'knob':<11}{'value':<9}{'mesh':<11}{'render ms':>10}{'bytes':>9}{'holds':>7}{'mask/own':>9}{'wrong %':>9}{'PSNR':>7}"
    print(head + "\n" + "-" * len(head), flush=True)
    for knob in args.knobs.split(","):
        option, values, more = KNOBS[knob]
        for mesh in args.meshes.split(","):
            for v in values:
                row, cmd = one_run(args, mesh, [option, v] + more)
                row.update({"knob": knob, "value": v, "mesh": mesh, "agents": args.agents, "command": cmd})
                out.append(row)
                extra = ""
                if "wrong_share_vs_unculled" in row:
                    extra = f"  (vs the whole mesh: {100 * row['wrong_share_vs_unculled']:.4f} %)"
                print(f"{knob:<11}{v:<9}{mesh:<11}{row['render_ms']:>10.1f}{row['bytes']:>9.0f}{row['holds']:>7.3f}"
                      f"{row['mask_to_own']:>9.3f}{100 * row['wrong_share']:>9.4f}{row['psnr_min']:>7.1f}{extra}", flush=True)
    if args.json:
        with open(args.json + ".tmp", "w") as f:
            json.dump({"width": args.width, "height": args.height, "agents": args.agents, "frames": args.frames,
                       "runs": out}, f, indent=1)
        os.replace(args.json + ".tmp", args.json)


if __name__ == "__main__":
    main()
