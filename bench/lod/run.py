#!/usr/bin/env python3
"""Level of detail (issue 27): the knob curve of render.lod_error.

For each mesh and each --lod-error value, `ecove render` runs P agents, each alone on one
llvmpipe thread (LP_NUM_THREADS=1, pinned to one core: one node with one core), over an orbit of
N frames with --lod on (0: --lod off, full detail). Every frame is compared with the single-node
reference drawn at full detail. It prints per value:

- the median per frame of the slowest agent's render (draw and read-back, RT of eq. 3.3);
- own triangles in the levels chosen and drawn (after culling), as shares of the owned ones;
- the pixels that differ from the reference at all, and by more than 16 of 255 in a channel
  (visibly: a level's shading differs by less where its surface is right), and the PSNR;
- the agents' setup (clusters and the level of detail built, uploaded), the slowest.

    bench/lod/run.py [--meshes dragon.ply,data/large/dragon-x16.ply] [--errors 0,0.25,0.5,1,2,4]
        [--agents 4] [--frames 12] [--json FILE] [--plot FILE.png]

A mesh is a name in ECOVE_MESH_DIR (default ../shared/meshes) or a path.
"""
import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from ecove_bench import ECOVE, PIN, mesh_path  # noqa: E402


def render(args, mesh, error, out):
    lod = ["--lod", "off"] if error == 0 else ["--lod", "on", "--lod-error", str(error)]
    cmd = [args.ecove, "render", mesh, "--agents", str(args.agents), "--frames", str(args.frames), "--width",
           str(args.width), "--height", str(args.height), "--no-png", "-o", out] + lod + args.extra.split()
    p = subprocess.run(PIN + cmd, env=dict(os.environ, LP_NUM_THREADS="1"), capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"lod: {' '.join(cmd)} failed:\n{p.stderr}")
    with open(os.path.join(out, "timings.json")) as f:
        return json.load(f), " ".join(cmd)


def summary(doc):
    frames = doc["frames"]
    owned = doc["faces"]
    pixels = doc["width"] * doc["height"]
    psnr = [f["psnr_db"] for f in frames if f["psnr_db"] != "inf"]
    return {
        "rt_ms": statistics.median(f["timings_ms"]["RT_max"] for f in frames),
        "cut_share": statistics.mean(sum(a["own_cut"] for a in f["agents"]) / owned for f in frames),
        "drawn_share": statistics.mean(sum(a["own_triangles"] for a in f["agents"]) / owned for f in frames),
        "lod_level": statistics.mean(a["lod_level"] for f in frames for a in f["agents"]),
        "mismatched_share": statistics.mean(f["mismatched_pixels"] / pixels for f in frames),
        "visibly_wrong_share": statistics.mean(f["visibly_wrong_pixels"] / pixels for f in frames),
        "visibly_wrong_worst": max(f["visibly_wrong_pixels"] / pixels for f in frames),
        "psnr_db": statistics.median(psnr) if psnr else float("inf"),
        "setup_ms": max(n["agent_scene_ms"] for n in doc["nodes"]),
        "lod_groups": sum(n["lod_groups"] for n in doc["nodes"]),
    }


def plot(rows, path):
    """Per mesh: RT and the visibly wrong share against lod_error."""
    if not shutil.which("gnuplot"):
        sys.exit("lod: --plot needs gnuplot (apt-get install gnuplot-nox)")
    meshes = list(dict.fromkeys(r["mesh"] for r in rows))
    with tempfile.TemporaryDirectory() as tmp:
        script = [f"set terminal pngcairo size {560 * len(meshes)},420 font ',10'", f"set output '{path}'",
                  f"set multiplot layout 1,{len(meshes)}", "set grid", "set key right center",
                  "set xlabel 'render.lod\\_error (pixels; 0: full detail)'", "set ylabel 'slowest agent RT (ms)'",
                  "set y2label 'pixels (%)'", "set y2tics", "set ytics nomirror", "set logscale y2"]
        for mesh in meshes:
            data = os.path.join(tmp, os.path.basename(mesh) + ".tsv")
            with open(data, "w") as f:
                for r in rows:
                    if r["mesh"] == mesh:
                        s = r["summary"]
                        f.write(f"{r['lod_error']}\t{s['rt_ms']}\t{max(100 * s['mismatched_share'], 1e-4)}\t"
                                f"{max(100 * s['visibly_wrong_share'], 1e-4)}\n")
            script += [f"set title '{os.path.basename(mesh)}, P = {rows[0]['agents']}, one llvmpipe thread a node'",
                       f"plot '{data}' u 1:2 w lp lw 2 pt 7 t 'RT (ms)', '' u 1:3 axes x1y2 w lp lw 2 dt 2 t 'pixels differing (%)',"
                       f" '' u 1:4 axes x1y2 w lp lw 2 pt 5 t 'pixels off by > 16/255 (%)'"]
        script.append("unset multiplot")
        subprocess.run(["gnuplot"], input="\n".join(script), text=True, check=True)
    print(f"wrote {path}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ecove", default=ECOVE)
    ap.add_argument("--meshes", default="dragon.ply,data/large/dragon-x16.ply")
    ap.add_argument("--errors", default="0,0.25,0.5,1,2,4")
    ap.add_argument("--agents", type=int, default=4)
    ap.add_argument("--frames", type=int, default=12)
    ap.add_argument("--width", type=int, default=1024)
    ap.add_argument("--height", type=int, default=768)
    ap.add_argument("--extra", default="", help="more ecove render options, e.g. \"--masks flattened\"")
    ap.add_argument("--json")
    ap.add_argument("--plot")
    args = ap.parse_args()
    rows = []
    for name in args.meshes.split(","):
        mesh = name if os.path.exists(name) else mesh_path(name, "lod")
        for error in [float(e) for e in args.errors.split(",")]:
            with tempfile.TemporaryDirectory() as out:
                doc, cmd = render(args, mesh, error, out)
            s = summary(doc)
            rows.append({"mesh": name, "lod_error": error, "agents": args.agents, "frames": args.frames,
                         "size": f"{args.width}x{args.height}", "command": cmd, "summary": s})
            print(f"  {name} lod_error {error}: RT {s['rt_ms']:.1f} ms, visibly wrong {100 * s['visibly_wrong_share']:.3f}%",
                  file=sys.stderr)
    print(f"{'mesh':<28}{'lod_error':>10}{'RT ms':>8}{'vs 0':>6}{'cut':>7}{'drawn':>7}{'level':>7}{'differ %':>10}"
          f"{'>16 %':>8}{'worst %':>9}{'PSNR dB':>9}{'setup ms':>10}")
    for r in rows:
        s = r["summary"]
        base = next(x["summary"]["rt_ms"] for x in rows if x["mesh"] == r["mesh"])
        print(f"{r['mesh']:<28}{r['lod_error']:>10g}{s['rt_ms']:>8.1f}{s['rt_ms'] / base:>6.2f}{s['cut_share']:>7.3f}"
              f"{s['drawn_share']:>7.3f}{s['lod_level']:>7.2f}{100 * s['mismatched_share']:>10.3f}{100 * s['visibly_wrong_share']:>8.3f}"
              f"{100 * s['visibly_wrong_worst']:>9.3f}{s['psnr_db']:>9.1f}{s['setup_ms']:>10.0f}")
    print(f"(P = {args.agents}, {args.frames} orbit frames at {args.width}x{args.height}, one llvmpipe thread per agent pinned "
          f"to one core; cut and drawn: own triangles in the levels chosen and drawn, shares of the mesh; 'vs 0': RT against "
          f"the first value; pixels against the full-detail reference, means over the frames, 'worst' the worst frame)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)
        print(f"wrote {args.json}")
    if args.plot:
        plot(rows, args.plot)


if __name__ == "__main__":
    main()
