#!/usr/bin/env python3
"""Occlusion culling (issue 27): what each node draws and how long it takes, with and without.

For each mesh and cluster size, `ecove render` runs P agents, each alone on one llvmpipe thread
(LP_NUM_THREADS=1, pinned to one core: one node with one core), over an orbit of N frames, with
--occlusion off and on alternately (--runs times each). It prints per configuration:

- own triangles drawn, as a share of the owned ones, averaged over the orbit and the agents;
- with --visibility, the share in clusters with a pixel on the visible surface (one occlusion
  query per cluster after each frame, in a run of its own): the least that culling whole
  clusters can draw;
- the median draw time of an agent (its draw, the first pass's depth read-back and pyramid
  included), the pyramid's share of it, and the ratio on / off;
- the frames' pixels that differ between on and off (the composited frames, PNG against PNG):
  it must be 0.

    bench/occlusion/run.py [--meshes dragon.ply,bunny.ply] [--agents 4] [--frames 24] [--runs 3]
        [--cluster-triangles 128,512] [--visibility] [--extra "--masks exact"] [--json FILE] [--plot FILE.png]

--plot (with --visibility) draws, for each mesh at the first cluster size, the share of the mesh
drawn as own triangles in every frame of the orbit: without culling, with it, and the clusters
that show (gnuplot).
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


def render(args, mesh, triangles, occlusion, out, visibility=False, png=True):
    cmd = [args.ecove, "render", mesh_path(mesh, "occlusion"), "--agents", str(args.agents), "--frames", str(args.frames),
           "--width", str(args.width), "--height", str(args.height), "--occlusion", occlusion,
           "--cluster-triangles", str(triangles), "-o", out]
    if not png:
        cmd.append("--no-png")
    if visibility:
        cmd.append("--visibility")
    cmd += args.extra.split()
    p = subprocess.run(PIN + cmd, env=dict(os.environ, LP_NUM_THREADS="1"), capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"occlusion: {' '.join(cmd)} failed:\n{p.stderr}")
    with open(os.path.join(out, "timings.json")) as f:
        return json.load(f), " ".join(cmd)


def frames_differ(a, b, frames):
    """Frames whose PNGs differ between folders a and b (the same encoder: equal pixels, equal bytes)."""
    n = 0
    for f in range(frames):
        name = f"frame_{f:04d}.png"
        with open(os.path.join(a, name), "rb") as x, open(os.path.join(b, name), "rb") as y:
            n += x.read() != y.read()
    return n


def per_frame(doc, key):
    return [sum(a[key] for a in f["agents"]) / doc["faces"] for f in doc["frames"]]


def plot(rows, path):
    """One panel per mesh: own triangles drawn per frame, off, on and showing."""
    if not shutil.which("gnuplot"):
        sys.exit("occlusion: --plot needs gnuplot (apt-get install gnuplot-nox)")
    picked = {}
    for r in rows:
        if "per_frame" in r and r["mesh"] not in picked:
            picked[r["mesh"]] = r
    if not picked:
        sys.exit("occlusion: --plot needs --visibility")
    with tempfile.TemporaryDirectory() as tmp:
        script = [f"set terminal pngcairo size {560 * len(picked)},420 font ',10'", f"set output '{path}'",
                  f"set multiplot layout 1,{len(picked)}", "set yrange [0:1.05]", "set key bottom left",
                  "set xlabel 'frame of the orbit (15 degrees apart)'", "set ylabel 'own triangles drawn / faces'", "set grid"]
        for mesh, r in picked.items():
            data = os.path.join(tmp, mesh + ".tsv")
            with open(data, "w") as f:
                pf = r["per_frame"]
                for i in range(len(pf["on"])):
                    f.write(f"{i}\t{pf['off'][i]}\t{pf['on'][i]}\t{pf['showing'][i]}\n")
            script += [f"set title '{mesh}, P = {r['agents']}, {r['cluster_triangles']} triangles a cluster'",
                       f"plot '{data}' u 1:2 w l lw 2 t 'no occlusion culling', '' u 1:3 w lp lw 2 pt 7 ps 0.6 t 'occlusion culling',"
                       f" '' u 1:4 w l lw 2 dt 2 t 'in clusters that show (the least whole clusters allow)'"]
        script.append("unset multiplot")
        subprocess.run(["gnuplot"], input="\n".join(script), text=True, check=True)
    print(f"wrote {path}")


def summary(doc):
    agents = [a for f in doc["frames"] for a in f["agents"]]
    owned = doc["faces"]
    share = statistics.mean(sum(a["own_triangles"] for a in f["agents"]) / owned for f in doc["frames"])
    out = {"own_share": share, "draw_ms": statistics.median(a["draw_ms"] for a in agents),
           "pyramid_ms": statistics.median(a["pyramid_ms"] for a in agents),
           "mask_triangles": statistics.median(a["mask_triangles"] for a in agents)}
    if "own_triangles_showing" in agents[0]:
        out["showing_share"] = statistics.mean(sum(a["own_triangles_showing"] for a in f["agents"]) / owned for f in doc["frames"])
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ecove", default=ECOVE)
    ap.add_argument("--meshes", default="dragon.ply,bunny.ply")
    ap.add_argument("--agents", type=int, default=4)
    ap.add_argument("--frames", type=int, default=24)
    ap.add_argument("--width", type=int, default=1024)
    ap.add_argument("--height", type=int, default=768)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--cluster-triangles", default="128,512")
    ap.add_argument("--visibility", action="store_true", help="also measure the clusters showing (a run of its own)")
    ap.add_argument("--extra", default="", help="more ecove render options, e.g. \"--masks exact\"")
    ap.add_argument("--json")
    ap.add_argument("--plot", help="PNG of the shares drawn per frame (needs --visibility)")
    args = ap.parse_args()
    rows = []
    for mesh in args.meshes.split(","):
        for tris in [int(t) for t in args.cluster_triangles.split(",")]:
            runs = {"off": [], "on": []}
            differ = 0
            cmd = ""
            for r in range(args.runs):
                with tempfile.TemporaryDirectory() as off, tempfile.TemporaryDirectory() as on:
                    # The first run of each pair writes PNGs to compare; timings come from every run.
                    png = r == 0
                    d_off, _ = render(args, mesh, tris, "off", off, png=png)
                    d_on, cmd = render(args, mesh, tris, "on", on, png=png)
                    if png:
                        differ = frames_differ(off, on, args.frames)
                runs["off"].append(summary(d_off))
                runs["on"].append(summary(d_on))
                print(f"  {mesh} {tris}: run {r + 1}/{args.runs}: draw {runs['off'][-1]['draw_ms']:.1f} ms off, "
                      f"{runs['on'][-1]['draw_ms']:.1f} ms on", file=sys.stderr)
            row = {"mesh": mesh, "cluster_triangles": tris, "agents": args.agents, "frames": args.frames,
                   "size": f"{args.width}x{args.height}", "extra": args.extra, "command": cmd, "frames_differing": differ}
            for k in ("off", "on"):
                row[k] = {m: statistics.median(x[m] for x in runs[k]) for m in runs[k][0]}
            row["draw_ratio"] = row["on"]["draw_ms"] / row["off"]["draw_ms"]
            if args.visibility:
                with tempfile.TemporaryDirectory() as vis:
                    d, _ = render(args, mesh, tris, "on", vis, visibility=True, png=False)
                row["showing_share"] = summary(d)["showing_share"]
                row["per_frame"] = {"off": per_frame(d_off, "own_triangles"), "on": per_frame(d, "own_triangles"),
                                    "showing": per_frame(d, "own_triangles_showing")}
            rows.append(row)
    print(f"{'mesh':<14}{'tris/cluster':>13}{'own drawn off':>15}{'on':>7}{'showing':>9}{'draw off ms':>13}{'on ms':>8}"
          f"{'pyramid ms':>12}{'on/off':>8}{'frames differing':>18}")
    for r in rows:
        show = f"{r['showing_share']:.3f}" if "showing_share" in r else "-"
        print(f"{r['mesh']:<14}{r['cluster_triangles']:>13}{r['off']['own_share']:>15.3f}{r['on']['own_share']:>7.3f}{show:>9}"
              f"{r['off']['draw_ms']:>13.1f}{r['on']['draw_ms']:>8.1f}{r['on']['pyramid_ms']:>12.2f}{r['draw_ratio']:>8.2f}"
              f"{r['frames_differing']:>18}")
    print(f"(P = {args.agents}, {args.frames} orbit frames at {args.width}x{args.height}, one llvmpipe thread per agent pinned to one core; "
          f"medians of {args.runs} runs, off and on alternating; shares of the mesh's faces drawn as own triangles)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)
        print(f"wrote {args.json}")
    if args.plot:
        plot(rows, args.plot)


if __name__ == "__main__":
    main()
