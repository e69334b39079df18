#!/usr/bin/env bash
# Bytes through the data server's host per frame, over the star and with direct links (issue 14):
# deploy/lan-scenario.sh with the compositor alone on h2 (--compositor own), the data server on
# h1 and an agent on each other host, runtime.direct_links false and true. Each is run at two
# frame counts; the difference of the data server's sealed bytes (in + out, its log's "sealed
# links" line) over the difference of frames is what one more frame costs h1, without the scene
# distribution both runs share. Prints a table and writes OUT/ds_bytes.json.
#
#   bench/lan/ds_bytes.sh OUT [--hosts H] [--delay MS] [--frames "20 120"] [--mesh M]
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
me=bench/lan/ds_bytes.sh
[ $# -ge 1 ] || { echo "usage: $me OUT [--hosts H] [--delay MS] [--frames \"F1 F2\"] [--mesh M]" >&2; exit 2; }
out=$1
shift
hosts=6 delay=0.5 frames="20 120" mesh=bunny.ply
while [ $# -gt 0 ]; do
  [ $# -ge 2 ] || { echo "$me: $1 needs a value" >&2; exit 2; }
  case "$1" in
    --hosts) hosts=$2 ;;
    --delay) delay=$2 ;;
    --frames) frames=$2 ;;
    --mesh) mesh=$2 ;;
    *) echo "$me: unknown option $1" >&2; exit 2 ;;
  esac
  shift 2
done
read -r f1 f2 <<<"$frames"
[[ "$f1" =~ ^[0-9]+$ && "$f2" =~ ^[0-9]+$ && "$f2" -gt "$f1" ]] || { echo "$me: --frames \"$frames\": expected two counts, the second larger" >&2; exit 2; }
mkdir -p "$out"
out=$(cd "$out" && pwd)
rows=$out/rows.jsonl
: >"$rows"
for direct in false true; do
  for f in "$f1" "$f2"; do
    dir=$out/direct_${direct}_$f
    echo "$me: direct_links = $direct, $f frames ..." >&2
    rc=0
    timeout 900 "$root/deploy/lan-scenario.sh" "$dir" --hosts "$hosts" --delay "$delay" --mesh "$mesh" --masks complement \
      --frames "$f" --compositor own --direct-links "$direct" >"$dir.log" 2>&1 || rc=$?
    python3 - "$dir" "$direct" "$f" "$rc" >>"$rows" <<'EOF'
import json, os, re, sys
d, direct, f, rc = sys.argv[1:]
row = {"direct_links": direct == "true", "frames": int(f), "ok": rc == "0"}
try:
    m = re.findall(r"sealed links: .*?; (\d+) bytes in, (\d+) out\)", open(os.path.join(d, "logs", "ds.log")).read())
    row["ds_bytes_in"], row["ds_bytes_out"] = int(m[-1][0]), int(m[-1][1])
    s = json.load(open(os.path.join(d, "out", "stats.json")))
    row["written"] = len(s["frames"])
    row["frame_interval_ms"] = s["summary"]["median_ms"]["frame_interval"]
except Exception as e:
    row["error"] = str(e)
print(json.dumps(row))
EOF
  done
done
python3 - "$rows" "$out/ds_bytes.json" "$hosts" "$delay" "$mesh" <<'EOF'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
result = {"hosts": int(sys.argv[3]), "delay_ms": float(sys.argv[4]), "mesh": sys.argv[5], "runs": rows, "per_frame": {}}
print(f"{'direct_links':<13} {'frames':>6} {'ok':>3} {'h1 bytes in':>12} {'h1 bytes out':>12} {'interval ms':>11}")
for r in rows:
    print(f"{str(r['direct_links']).lower():<13} {r['frames']:>6} {'yes' if r['ok'] else 'NO':>3} {r.get('ds_bytes_in', '-'):>12} "
          f"{r.get('ds_bytes_out', '-'):>12} {r.get('frame_interval_ms', 0):>11.1f}")
for direct in (False, True):
    a, b = [r for r in rows if r["direct_links"] == direct]
    if a["ok"] and b["ok"]:
        per = (b["ds_bytes_in"] + b["ds_bytes_out"] - a["ds_bytes_in"] - a["ds_bytes_out"]) / (b["frames"] - a["frames"])
        result["per_frame"]["direct" if direct else "star"] = per
        print(f"one more frame through h1, {'direct links' if direct else 'star'}: {per:,.0f} bytes")
json.dump(result, open(sys.argv[2], "w"), indent=1)
ok = all(r["ok"] for r in rows)
sys.exit(0 if ok else 1)
EOF
