#!/usr/bin/env python3
"""Per-node cost of the jigsaw against classical sort-last, and the frame time they model at P nodes.

Each agent renders alone with one llvmpipe thread (LP_NUM_THREADS=1) on one core (taskset -c 0),
so it stands for one node with one core; `ecove render` runs the agents one after another in one process and reports each
one's draw, readback, encode and bytes. The model of a frame at P nodes:

    frame = slowest node's (draw + readback) + slowest node's encode
            + all sub-image bytes over the compositor's link (1 Gbit/s) + composite

Run (about 4 minutes for the defaults):

    bench/jigsaw_scaling/run.py [--meshes bunny.ply,dragon.ply] [--agents 2,4,8] [--frames 8]
        [--width 1024 --height 768] [--link-gbit 1] [--extra "--cull back"] [--json FILE]

Prints one table row per (mesh, P, mode) and writes every run's numbers as JSON.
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


def run_render(ecove, mesh, agents, mode, args, extra):
    with tempfile.TemporaryDirectory() as out:
        cmd = [ecove, "render", mesh_path(mesh, "jigsaw_scaling"), "--agents", str(agents), "--frames", str(args.frames),
               "--width", str(args.width), "--height", str(args.height), "--mode", mode, "--no-png", "-o", out]
        cmd += extra
        env = dict(os.environ, LP_NUM_THREADS="1")
        p = subprocess.run(PIN + cmd, env=env, capture_output=True, text=True)
        if p.returncode != 0:
            sys.exit(f"jigsaw_scaling: {' '.join(cmd)} failed:\n{p.stderr}")
        with open(os.path.join(out, "timings.json")) as f:
            return json.load(f), " ".join(cmd)


def summarize(doc, link_gbit):
    frames = doc["frames"]
    # The first frame pays shader compilation: left out when there are more than 2.
    if len(frames) > 2:
        frames = frames[1:]
    rows = []
    for fr in frames:
        a = fr["agents"]
        render = max(x["draw_ms"] + x["readback_ms"] for x in a)
        encode = max(x["encode_ms"] for x in a)
        wire = fr["bytes"] * 8 / (link_gbit * 1e9) * 1e3
        cmp_ms = fr["timings_ms"]["CMP"]
        rows.append({"render": render, "encode": encode, "wire": wire, "composite": cmp_ms,
                     "model": render + encode + wire + cmp_ms, "bytes": fr["bytes"],
                     "wrong_share": fr["mismatched_share"],
                     "psnr": fr["psnr_db"] if isinstance(fr["psnr_db"], (int, float)) else float("inf"),
                     "triangles": fr["triangles_submitted_max"]})
    med = {k: statistics.median(r[k] for r in rows) for k in ("render", "encode", "wire", "composite", "model", "bytes",
                                                              "triangles")}
    med["wrong_share_max"] = max(r["wrong_share"] for r in rows)
    med["psnr_min"] = min(r["psnr"] for r in rows)
    nodes = doc["nodes"]
    med["mask_to_own_max"] = max(n["mask_to_own"] for n in nodes)
    med["share_of_whole_mesh_max"] = max(n["share_of_whole_mesh"] for n in nodes)
    med["cull"] = doc["cull"]
    return med


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--meshes", default="bunny.ply,dragon.ply")
    ap.add_argument("--agents", default="2,4,8")
    ap.add_argument("--modes", default="jigsaw,classic")
    ap.add_argument("--frames", type=int, default=8)
    ap.add_argument("--width", type=int, default=1024)
    ap.add_argument("--height", type=int, default=768)
    ap.add_argument("--link-gbit", type=float, default=1.0)
    ap.add_argument("--extra", default="", help="more `ecove render` options, for both modes")
    ap.add_argument("--json")
    ap.add_argument("--ecove", default=ECOVE)
    args = ap.parse_args()
    extra = args.extra.split()
    results = []
    head = (f"{'mesh':<11}{'P':>3} {'mode':<8}{'render':>8}{'encode':>8}{'wire':>7}{'CMP':>6}{'model':>8}"
            f"{'bytes':>10}{'wrong %':>9}{'mask/own':>9}{'holds':>7}")
    print(head + "\n" + "-" * len(head), flush=True)
    for mesh in args.meshes.split(","):
        for p in (int(x) for x in args.agents.split(",")):
            by_mode = {}
            for mode in args.modes.split(","):
                doc, cmd = run_render(args.ecove, mesh, p, mode, args, extra)
                m = summarize(doc, args.link_gbit)
                by_mode[mode] = m
                results.append({"mesh": mesh, "agents": p, "mode": mode, "command": " ".join(PIN + [f"env LP_NUM_THREADS=1 {cmd}"]),
                                "renderer": doc["renderer"], "median_ms": m, "frames": doc["frames"], "nodes": doc["nodes"]})
                print(f"{mesh:<11}{p:>3} {mode:<8}{m['render']:>8.1f}{m['encode']:>8.2f}{m['wire']:>7.2f}"
                      f"{m['composite']:>6.2f}{m['model']:>8.1f}{m['bytes']:>10.0f}{100 * m['wrong_share_max']:>9.4f}"
                      f"{m['mask_to_own_max']:>9.3f}{m['share_of_whole_mesh_max']:>7.3f}", flush=True)
            if "jigsaw" in by_mode and "classic" in by_mode:
                j, c = by_mode["jigsaw"], by_mode["classic"]
                print(f"{'':<15}jigsaw/classic: render {j['render'] / c['render']:.2f}, model {j['model'] / c['model']:.2f}",
                      flush=True)
                results.append({"mesh": mesh, "agents": p, "ratio": {"render": j["render"] / c["render"],
                                                                     "model": j["model"] / c["model"]}})
    if args.json:
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        with open(args.json + ".tmp", "w") as f:
            json.dump({"link_gbit": args.link_gbit, "width": args.width, "height": args.height, "runs": results}, f, indent=1)
        os.replace(args.json + ".tmp", args.json)


if __name__ == "__main__":
    main()
