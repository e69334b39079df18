#!/usr/bin/env bash
# ParaView 5.11 / IceT sort-last baseline: pvbatch with 1, 2, 4 MPI ranks, Mesa llvmpipe under Xvfb.
# See README.md. Environment knobs:
#   ECOVE_MESH_DIR  mesh folder (default: <repo root>/../shared/meshes)
#   PV_MESHES       meshes to run            (default: "bunny dragon")
#   PV_SIZES        image sizes              (default: "1024x768 1920x1080")
#   PV_RANKS        rank counts              (default: "1 2 4")
#   PV_FRAMES       timed frames per run     (default: 50)
#   PV_REPEATS      runs per configuration   (default: 1)
#   PV_TIMEOUT      seconds per run          (default: 300)
#   PV_OUT          output folder            (default: bench/paraview/results)
set -u -o pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/../.." && pwd)"
MESH_DIR="${ECOVE_MESH_DIR:-$REPO/../shared/meshes}"
MESHES="${PV_MESHES:-bunny dragon}"
SIZES="${PV_SIZES:-1024x768 1920x1080}"
RANKS="${PV_RANKS:-1 2 4}"
FRAMES="${PV_FRAMES:-50}"
REPEATS="${PV_REPEATS:-1}"
TMO="${PV_TIMEOUT:-300}"
OUT="${PV_OUT:-$HERE/results}"
PY=/usr/bin/python3          # Debian's python (has paraview, numpy, PIL); not a pyenv shim

# --- install (only what is missing) -------------------------------------------------------------
need=()
for pkg in paraview python3-paraview openmpi-bin xvfb; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || need+=("$pkg")
done
if ((${#need[@]})); then
  echo "installing: ${need[*]}"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO=sudo
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get update -qq
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -q "${need[@]}" || { echo "apt-get failed"; exit 1; }
fi
for b in pvbatch mpiexec Xvfb timeout; do command -v "$b" >/dev/null || { echo "missing $b"; exit 1; }; done
[ -d "$MESH_DIR" ] || { echo "mesh folder not found: $MESH_DIR"; exit 1; }
MESH_DIR="$(cd "$MESH_DIR" && pwd)"

# --- one Xvfb on a free display for all ranks ---------------------------------------------------
DPY=""
for d in $(seq 57 99); do
  if [ ! -e "/tmp/.X$d-lock" ] && [ ! -e "/tmp/.X11-unix/X$d" ]; then DPY=$d; break; fi
done
[ -n "$DPY" ] || { echo "no free X display in :57..:99"; exit 1; }
mkdir -p "$OUT"
Xvfb ":$DPY" -screen 0 1920x1080x24 -nolisten tcp >"$OUT/xvfb.log" 2>&1 &
XVFB_PID=$!
cleanup() { kill "$XVFB_PID" 2>/dev/null; wait "$XVFB_PID" 2>/dev/null; }
trap cleanup EXIT
trap 'exit 130' INT TERM
for _ in $(seq 50); do [ -e "/tmp/.X11-unix/X$DPY" ] && break; sleep 0.1; done
kill -0 "$XVFB_PID" 2>/dev/null || { echo "Xvfb :$DPY failed to start (see $OUT/xvfb.log)"; exit 1; }
echo "Xvfb :$DPY (pid $XVFB_PID); meshes from $MESH_DIR; output in $OUT"

if [ "$(id -u)" -eq 0 ]; then export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1; fi
XOPT=(); [ -n "${LP_NUM_THREADS:-}" ] && XOPT=(-x LP_NUM_THREADS)

# --- runs ---------------------------------------------------------------------------------------
runs_file="$OUT/runs.txt"; : >"$runs_file"
for mesh in $MESHES; do
  mpath="$MESH_DIR/$mesh.ply"
  [ -f "$mpath" ] || { echo "missing mesh $mpath"; echo "$mesh - - - missing $mpath" >>"$runs_file"; continue; }
  for size in $SIZES; do
    w=${size%x*}; h=${size#*x}
    for rep in $(seq "$REPEATS"); do
      for np in $RANKS; do
        tag="${mesh}_${size}_np${np}_r${rep}"
        json="$OUT/$tag.json"; log="$OUT/$tag.log"; png="$OUT/${mesh}_${size}_np${np}.png"
        rm -f "$json"
        load0=$(cut -d' ' -f1 /proc/loadavg)
        start=$(date +%s)
        DISPLAY=":$DPY" timeout -k 10 "$TMO" mpiexec -np "$np" --oversubscribe --bind-to none \
            --mca btl self,vader "${XOPT[@]}" \
            pvbatch --force-offscreen-rendering --disable-xdisplay-test \
            "$HERE/pv_render.py" "$mpath" "$w" "$h" "$FRAMES" "$json" "$png" >"$log" 2>&1
        rc=$?
        secs=$(( $(date +%s) - start ))
        status=ok
        if [ $rc -eq 124 ] || [ $rc -eq 137 ]; then status=timeout
        elif [ $rc -ne 0 ] || [ ! -s "$json" ]; then status="failed_rc$rc"; fi
        load1=$(cut -d' ' -f1 /proc/loadavg)
        echo "$mesh $size $np $rep $status $json $secs $load0 $load1" >>"$runs_file"
        printf '%-7s %-9s np=%d rep=%d %-8s %3ds load %s->%s  %s\n' "$mesh" "$size" "$np" "$rep" "$status" \
          "$secs" "$load0" "$load1" "$(grep -h '^PVRESULT' "$log" | tail -1 | sed 's/^PVRESULT //')"
      done
    done
  done
done

# --- combine ------------------------------------------------------------------------------------
"$PY" - "$runs_file" "$OUT" <<'PYEOF'
import json, os, platform, statistics, subprocess, sys, datetime
runs_file, out = sys.argv[1], sys.argv[2]
rows = {}
for line in open(runs_file):
    p = line.split()
    if len(p) < 5 or p[1] == "-":
        continue
    mesh, size, np_, rep, status, path = p[0], p[1], int(p[2]), int(p[3]), p[4], p[5]
    r = rows.setdefault((mesh, size, np_), {"mesh": mesh, "size": size, "ranks": np_, "runs": []})
    run = {"repeat": rep, "status": status, "json": os.path.basename(path),
           "wall_s": int(p[6]) if len(p) > 6 else None,
           "loadavg1_before": float(p[7]) if len(p) > 7 else None,
           "loadavg1_after": float(p[8]) if len(p) > 8 else None}
    if status == "ok":
        d = json.load(open(path))
        run.update(median_ms=d["median_ms"], composite_ms=d["composite_ms"],
                   icet_total_draw_ms=(d["icet_median_ms"] or {}).get("total_draw") if np_ > 1 else None,
                   p10_ms=sorted(d["render_ms"])[len(d["render_ms"]) // 10],
                   p90_ms=sorted(d["render_ms"])[(9 * len(d["render_ms"])) // 10],
                   cells=d["cells"], frames=d["frames"])
    r["runs"].append(run)
for r in rows.values():
    ok = [x for x in r["runs"] if x["status"] == "ok"]
    r["median_ms"] = statistics.median([x["median_ms"] for x in ok]) if ok else None
    c = [x["composite_ms"] for x in ok if x.get("composite_ms") is not None]
    r["composite_ms"] = statistics.median(c) if c else None
    r["status"] = "ok" if len(ok) == len(r["runs"]) else ",".join(sorted({x["status"] for x in r["runs"]}))

# Image check: each multi-rank screenshot against the 1-rank one (pixels differing by > 16 in any channel).
try:
    import numpy as np
    from PIL import Image
    for (mesh, size, np_), r in rows.items():
        a, b = os.path.join(out, f"{mesh}_{size}_np1.png"), os.path.join(out, f"{mesh}_{size}_np{np_}.png")
        if np_ > 1 and os.path.exists(a) and os.path.exists(b):
            ia = np.asarray(Image.open(a).convert("RGB"), dtype=np.int16)
            ib = np.asarray(Image.open(b).convert("RGB"), dtype=np.int16)
            if ia.shape == ib.shape:
                r["pixels_differing_from_1rank"] = int((np.abs(ia - ib).max(axis=2) > 16).sum())
except ImportError:
    pass

def ver(cmd):
    try:
        return subprocess.run(cmd, capture_output=True, text=True, timeout=30).stdout.strip().splitlines()[0]
    except Exception:
        return None
res = {
    "benchmark": "ParaView pvbatch + IceT sort-last, Mesa llvmpipe under Xvfb",
    "date": datetime.datetime.now().isoformat(timespec="seconds"),
    "host": platform.node(), "cpus": os.cpu_count(),
    "paraview": ver(["dpkg-query", "-W", "-f=${Version}", "paraview"]),
    "openmpi": ver(["dpkg-query", "-W", "-f=${Version}", "openmpi-bin"]),
    "lp_num_threads": os.environ.get("LP_NUM_THREADS"),
    "rows": sorted(rows.values(), key=lambda r: (r["mesh"], int(r["size"].split("x")[0]), r["ranks"])),
}
json.dump(res, open(os.path.join(out, "results.json"), "w"), indent=1)

f = lambda v: "%.1f" % v if v is not None else "-"
print("\n| mesh | size | ranks | median ms | composite ms | p10-p90 ms | load before->after | px diff vs 1 rank | status |")
print("|---|---|---|---|---|---|---|---|---|")
for r in res["rows"]:
    ok = [x for x in r["runs"] if x["status"] == "ok"]
    spread = "; ".join("%s-%s" % (f(x["p10_ms"]), f(x["p90_ms"])) for x in ok) or "-"
    med = f(r["median_ms"]) + (" (runs: %s)" % ", ".join(f(x["median_ms"]) for x in ok) if len(ok) > 1 else "")
    loads = "; ".join("%s->%s" % (x["loadavg1_before"], x["loadavg1_after"]) for x in r["runs"]) or "-"
    print("| %s | %s | %d | %s | %s | %s | %s | %s | %s |" % (r["mesh"], r["size"], r["ranks"], med,
          f(r["composite_ms"]), spread, loads, r.get("pixels_differing_from_1rank", "-"), r["status"]))
print("\nwrote", os.path.join(out, "results.json"))
PYEOF
