#!/usr/bin/python3
"""The live view's figures (issue 15), measured on one `ecove cluster` run each:

  1. viewers: the cluster's frame rate (frames written, from stats.json's written_wall_ns) in
     alternating phases with no viewer and with N viewers connected (WebSocket clients that read
     and acknowledge every frame as the page does, without decoding it, at nice 19: they share
     the cluster's two cores, where real viewers would be on their own machines);
  2. input to picture: a headless chromium page is dragged; the page's own measurement, from the
     input event to the first frame drawn for it, against the frame interval and the encode;
  3. JPEG quality against bytes per frame, encode time and PSNR against the lossless PNG frame;
  4. flood: a page's first frame after opening it, and how many of a flood of views are forwarded
     to the data server after coalescing (timings the tests leave to the bench).

    bench/web/live_view_bench.py [--ecove BIN] [--mesh bunny.ply] [--agents 2] [--size 640x480]
                                 [--viewers 8] [--phase 6] [--rounds 3] [--nice 19] [--drags 20] [--flood 3000]
                                 [--parts viewers,input,quality,flood] [--json FILE]

Prints a table per part; --json writes every figure. Needs deploy/install-deps.sh --browser.
"""
import argparse
import io
import json
import math
import os
import re
import signal
import statistics
import subprocess
import sys
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, os.path.join(ROOT, "tests", "web"))
from wsclient import WsClient  # noqa: E402
import live_view_test as lvt  # noqa: E402


def start(args, out, extra=()):
    os.makedirs(out, exist_ok=True)
    w, h = args.size.split("x")
    log = open(os.path.join(out, "cluster.log"), "w")
    cmd = [args.ecove, "cluster", "-p", str(args.agents), "--mesh", args.mesh, "--frames", "0", "--width", w,
           "--height", h, "--no-reference", "--serve", "0", "--out", os.path.join(out, "run"), *extra]
    p = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    text = lambda: open(os.path.join(out, "cluster.log"), errors="replace").read()  # noqa: E731
    m = lvt.wait_for(lambda: re.search(r"live view at http://127.0.0.1:(\d+)/", text()), 600, 0.2)
    if not m or not lvt.wait_for(lambda: "cluster ready" in text(), 600, 0.2):
        p.kill()
        raise RuntimeError("the cluster did not start:\n" + text())
    return p, int(m.group(1))


def stop(p, out):
    os.killpg(p.pid, signal.SIGINT)
    p.wait(60)
    with open(os.path.join(out, "run", "stats.json")) as f:
        return json.load(f)


class Reader(threading.Thread):
    """A viewer that takes every frame (and acknowledges it) without decoding it. At nice 19
    (--nice): its few percent of a core come from what the cluster leaves, as when the viewers
    sit on other machines; if it fell behind, it would lose frames and show it in frames/s."""

    def __init__(self, port, nice):
        super().__init__(daemon=True)
        self.nice = nice
        self.ws = WsClient("127.0.0.1", port)
        self.frames = 0
        self.bytes = 0
        self.running = True
        self.start()

    def run(self):
        os.nice(self.nice)  # this thread only (Linux: niceness is per thread)
        try:
            while self.running:
                info, img = self.ws.recv_frame()
                self.frames += 1
                self.bytes += len(img)
        except Exception:
            pass

    def close(self):
        self.running = False
        self.ws.close()


def cpu_s(pid=None):
    """CPU seconds (user + system) of process `pid`, or of this one (all its threads)."""
    if pid is None:
        t = os.times()
        return t.user + t.system
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def part_viewers(args, out):
    p, port = start(args, out)
    ecove_pid = int(subprocess.check_output(["pgrep", "-s", str(p.pid), "-f", "ecove cluster"]).split()[0])
    phases = []  # (viewers, t0, t1) in wall-clock ns
    got = {}
    try:
        time.sleep(2.0)  # past the first frames' warm-up
        for r in range(args.rounds):
            for n in (0, args.viewers):
                readers = [Reader(port, args.nice) for _ in range(n)]
                time.sleep(1.0)  # connected, frames flowing
                t0, c0, s0, f0 = time.time_ns(), cpu_s(), cpu_s(ecove_pid), sum(x.frames for x in readers)
                time.sleep(args.phase)
                t1, c1, s1, f1 = time.time_ns(), cpu_s(), cpu_s(ecove_pid), sum(x.frames for x in readers)
                phases.append((n, t0, t1, (c1 - c0) / args.phase, (s1 - s0) / args.phase))
                got.setdefault(n, []).append((f1 - f0) / max(1, n) / ((t1 - t0) * 1e-9))
                for x in readers:
                    x.close()
                print(f"  round {r + 1}: {n} viewers ... done", file=sys.stderr, flush=True)
    finally:
        stats = stop(p, out)
    written = [f["written_wall_ns"] for f in stats["frames"]]
    rows = []
    for n, t0, t1, clients_cpu, cluster_cpu in phases:
        k = sum(1 for t in written if t0 <= t < t1)
        rows.append({"viewers": n, "fps": k / ((t1 - t0) * 1e-9), "clients_cores": clients_cpu, "cluster_cores": cluster_cpu})
    none = [r["fps"] for r in rows if r["viewers"] == 0]
    many = [r["fps"] for r in rows if r["viewers"] == args.viewers]
    w = stats["summary"]["web"]
    return {"phases": rows, "fps_no_viewer_median": statistics.median(none),
            "fps_with_viewers_median": statistics.median(many),
            "ratio": statistics.median(many) / statistics.median(none),
            "frames_per_viewer_per_s_median": statistics.median(got[args.viewers]),
            "encode_ms_mean": w["encode_ms_mean"], "image_bytes_mean": w["image_bytes_mean"],
            "frames_dropped": w["frames_dropped"], "frames_sent": w["frames_sent"]}


def part_input(args, out):
    p, port = start(args, out)
    d = lvt.browser()
    try:
        lvt.open_view(d, f"http://127.0.0.1:{port}/", 10)
        time.sleep(1.0)
        for i in range(args.drags):
            n = len(lvt.page(d, "window.ecove.latencies"))
            lvt.drag(d, 40 if i % 2 == 0 else -40, 10 if i % 4 < 2 else -10)
            lvt.wait_for(lambda: len(lvt.page(d, "window.ecove.latencies")) > n, 5)
            time.sleep(0.3)
        lat = lvt.page(d, "window.ecove.latencies")
        infos = lvt.page(d, "window.ecove.frameLog.length")
        transit = sorted(lvt.page(d, "window.ecove.transit"))
        in_page = sorted(lvt.page(d, "window.ecove.inPage"))
        to_page = sorted(lvt.page(d, "window.ecove.toPage"))
    finally:
        d.quit()
        stats = stop(p, out)
    interval = stats["summary"]["median_ms"]["frame_interval"]
    dispatch_to_composited = stats["summary"]["median_ms"]["latency"]
    enc = stats["summary"]["web"]["encode_ms_mean"]
    lat.sort()
    med = statistics.median(lat)
    return {"drags": args.drags, "latencies_ms": lat, "median_ms": med, "p90_ms": lat[int(0.9 * (len(lat) - 1))],
            "frame_interval_ms": interval, "encode_ms": enc, "target_ms": 2 * interval + enc,
            "median_in_intervals": med / interval, "frames_seen": infos,
            "dispatch_to_composited_ms": dispatch_to_composited, "composited_to_drawn_ms": statistics.median(transit),
            "arrived_to_drawn_ms": statistics.median(in_page), "encoded_to_arrived_ms": statistics.median(to_page),
            "send_wait_ms_mean": stats["summary"]["web"]["send_wait_ms_mean"],
            "server_input_to_encoded_ms": sorted(stats["summary"]["web"]["input_to_encoded_ms"]),
            "server_input_to_encoded_median_ms": stats["summary"]["web"]["input_to_encoded_ms_median"],
            "send_write_ms_mean": stats["summary"]["web"]["send_write_ms_mean"]}


def part_flood(args, out):
    """The figures the live-view tests leave to the bench: a page's first frame (seconds from
    opening it), and how many views of a flood reach the data server after coalescing."""
    p, port = start(args, out)
    firsts, floods = [], []
    try:
        time.sleep(1.0)
        for _ in range(args.rounds):
            d = lvt.browser()
            try:
                _, took = lvt.open_view(d, f"http://127.0.0.1:{port}/", 60)
                firsts.append(took)
            finally:
                d.quit()
        ws = WsClient("127.0.0.1", port)
        ws.recv_text()
        base = 0
        for _ in range(args.rounds):
            before = forwarded_so_far(out)
            for i in range(1, args.flood + 1):
                ws.send_json({"type": "view", "yaw": (base + i) * 0.1, "pitch": 10, "distance": 3, "input": base + i})
            base += args.flood
            while ws.recv_frame()[0]["view"]["input"] != base:
                pass
            time.sleep(1.5)  # stats.json is flushed about once a second
            floods.append(forwarded_so_far(out) - before)
        ws.close()
    finally:
        stop(p, out)
    return {"first_frame_s": firsts, "first_frame_s_median": statistics.median(firsts), "flood": args.flood,
            "forwarded_per_flood": floods, "forwarded_share_median": statistics.median(floods) / args.flood}


def forwarded_so_far(out):
    with open(os.path.join(out, "run", "stats.json")) as f:
        return json.load(f)["summary"]["web"]["inputs_forwarded"]


def psnr(a, b):
    from PIL import Image
    x = Image.open(io.BytesIO(a)).convert("RGB").tobytes()
    y = Image.open(io.BytesIO(b)).convert("RGB").tobytes()
    mse = sum((p - q) ** 2 for p, q in zip(x[::7], y[::7])) / len(x[::7])
    return math.inf if mse == 0 else 10 * math.log10(255 ** 2 / mse)


def part_quality(args, out):
    rows = []
    for q in args.qualities:
        o = os.path.join(out, f"q{q}")
        p, port = start(args, o, ["--jpeg-quality", str(q)])
        try:
            ws = WsClient("127.0.0.1", port)
            ws.recv_text()
            ws.send_json({"type": "view", "yaw": 30, "pitch": 20, "distance": 2.5, "input": 1})
            while ws.recv_frame()[0]["view"]["input"] != 1:
                pass
            sizes, encs = [], []
            for _ in range(30):
                info, jpg = ws.recv_frame()
                sizes.append(len(jpg))
                encs.append(info["encode_ms"])
            ws.send_json({"type": "options", "image": "png"})
            while True:
                info, png = ws.recv_frame()
                if info["image"] == "png":
                    break
            png_sizes, png_encs = [], []
            for _ in range(10):
                info, png = ws.recv_frame()
                png_sizes.append(len(png))
                png_encs.append(info["encode_ms"])
            ws.close()
        finally:
            stop(p, o)
        rows.append({"format": f"jpeg q{q}", "bytes_median": statistics.median(sizes), "encode_ms_median": statistics.median(encs),
                     "psnr_db": psnr(jpg, png)})
        print(f"  quality {q} ... done", file=sys.stderr, flush=True)
    rows.append({"format": "png", "bytes_median": statistics.median(png_sizes), "encode_ms_median": statistics.median(png_encs),
                 "psnr_db": math.inf})
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ecove", default=os.path.join(ROOT, "build", "src", "app", "ecove"))
    ap.add_argument("--mesh", default="bunny.ply")
    ap.add_argument("--agents", type=int, default=2)
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--viewers", type=int, default=8)
    ap.add_argument("--phase", type=float, default=6.0)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--nice", type=int, default=19, help="niceness of the viewers' threads (0: compete with the cluster)")
    ap.add_argument("--drags", type=int, default=20)
    ap.add_argument("--qualities", type=int, nargs="*", default=[50, 70, 80, 90, 95])
    ap.add_argument("--flood", type=int, default=3000, help="views sent back to back in each round of --parts flood")
    ap.add_argument("--parts", default="viewers,input,quality,flood")
    ap.add_argument("--out", default="/tmp/ecove-web-bench")
    ap.add_argument("--json")
    args = ap.parse_args()
    res = {"mesh": args.mesh, "agents": args.agents, "size": args.size}
    parts = args.parts.split(",")
    if "viewers" in parts:
        print(f"viewers: {args.rounds} rounds of {args.phase:g} s with 0 and {args.viewers} viewers", file=sys.stderr)
        v = res["viewers"] = part_viewers(args, os.path.join(args.out, "viewers"))
        print(f"\n{'phase':<8}{'viewers':>8}{'cluster fps':>13}{'cluster cores':>15}{'viewers cores':>15}")
        for i, r in enumerate(v["phases"]):
            print(f"{i + 1:<8}{r['viewers']:>8}{r['fps']:>13.1f}{r['cluster_cores']:>15.2f}{r['clients_cores']:>15.2f}")
        print(f"median fps: {v['fps_no_viewer_median']:.1f} with no viewer, {v['fps_with_viewers_median']:.1f} with {args.viewers} "
              f"(x{v['ratio']:.3f}; target >= 0.9); each viewer got {v['frames_per_viewer_per_s_median']:.1f} frames/s, "
              f"{v['image_bytes_mean']:.0f} bytes, encoded in {v['encode_ms_mean']:.2f} ms")
    if "input" in parts:
        print(f"input to picture: {args.drags} drags in headless chromium", file=sys.stderr)
        res["input"] = part_input(args, os.path.join(args.out, "input"))
        # Figures the run did not give (None) print as nan; the JSON keeps them null.
        r = {k: (float("nan") if v is None else [float("nan")] if k.endswith("_ms") and v == [] else v)
             for k, v in res["input"].items()}
        print(f"\ninput to picture: median {r['median_ms']:.0f} ms, p90 {r['p90_ms']:.0f} ms over {len(r['latencies_ms'])} drags; "
              f"frame interval {r['frame_interval_ms']:.1f} ms, encode {r['encode_ms']:.2f} ms: "
              f"target 2 intervals + encode = {r['target_ms']:.0f} ms (median = {r['median_in_intervals']:.2f} intervals)\n"
              f"  its parts (medians): viewpoint dispatch to composited {r['dispatch_to_composited_ms']:.1f} ms, "
              f"composited to drawn in the page {r['composited_to_drawn_ms']:.1f} ms, of which arrival to drawn "
              f"(decoding, drawing) {r['arrived_to_drawn_ms']:.1f} ms and encoded to arrived {r['encoded_to_arrived_ms']:.1f} ms\n"
              f"  in the server: input arrived to its frame encoded, median {r['server_input_to_encoded_median_ms']:.1f} ms, "
              f"max {max(r['server_input_to_encoded_ms']):.1f} ms (= {r['server_input_to_encoded_median_ms'] / r['frame_interval_ms']:.2f} and "
              f"{max(r['server_input_to_encoded_ms']) / r['frame_interval_ms']:.2f} intervals)\n"
              f"  in the server (means): encoded to its write {r['send_wait_ms_mean']:.1f} ms (the page's acks pace it), "
              f"the write {r['send_write_ms_mean']:.2f} ms")
    if "quality" in parts:
        print("JPEG quality against bytes per frame", file=sys.stderr)
        rows = res["quality"] = part_quality(args, os.path.join(args.out, "quality"))
        print(f"\n{'image':<10}{'bytes/frame':>12}{'encode ms':>11}{'PSNR dB':>9}")
        for r in rows:
            print(f"{r['format']:<10}{r['bytes_median']:>12.0f}{r['encode_ms_median']:>11.2f}{r['psnr_db']:>9.1f}")
    if "flood" in parts:
        print(f"first frame and a flood of {args.flood} views, {args.rounds} rounds", file=sys.stderr)
        r = res["flood"] = part_flood(args, os.path.join(args.out, "flood"))
        print(f"\na page's first frame: median {r['first_frame_s_median']:.2f} s after opening it "
              f"({', '.join(f'{x:.2f}' for x in r['first_frame_s'])}); target 5 s")
        print(f"a flood of {r['flood']} views: {', '.join(map(str, r['forwarded_per_flood']))} forwarded to the data server "
              f"(median {100 * r['forwarded_share_median']:.1f} %)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=2, default=lambda x: None)
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
