#!/usr/bin/env bash
# Map accuracy on six synthetic dives (not a test; see docs/map.md): `reefmesh run` (2 threads)
# + `reefmesh eval` on the bundled sample dive, four 8 s dives rendered like it (seeds 3-6) and
# the 6 s 1280x720 dive of run_benchmark.sh; one line per dive (median / p90 vertex error,
# completeness, ATE, drift, wall) and the means. One dive's trajectory error swings with tiny
# input changes (docs/map.md), so settings are compared on all six.
# Usage: benchmarks/map_dives.sh [path/to/reefmesh] [WORK] [--set key=value ...]
# The dives are rendered once into WORK (default /tmp/reefmesh_map_dives; about 3 minutes).
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=$(realpath "${1:-build/bin/reefmesh}")
WORK=${2:-/tmp/reefmesh_map_dives}
shift 2 || shift $#
mkdir -p "$WORK"
render() {  # name, synth arguments...
  local name=$1
  shift
  if [[ ! -f $WORK/$name/right.mp4 ]]; then
    echo "rendering $name"
    "$BIN" synth "$@" --out "$WORK/$name" > "$WORK/$name.synth.log" 2>&1
  fi
}
for seed in 3 4 5 6; do
  render "seed$seed" --config config/synth_sample.yaml --seed "$seed" --duration 8
done
render benchmark_6s --preset clear --seed 1 --duration 6 --set right_offset_frames=0
SUMMARY=$WORK/summary.txt
: > "$SUMMARY"
for name in sample seed3 seed4 seed5 seed6 benchmark_6s; do
  dive=$WORK/$name
  [[ $name == sample ]] && dive=$(pwd)/videos/sample
  out=$WORK/out_$name
  rm -rf "$out"
  "$BIN" run --left "$dive/left.mp4" --right "$dive/right.mp4" --calib "$dive/calib.yaml" \
    --out "$out" --threads 2 "$@" > "$out.log" 2>&1
  "$BIN" eval --gt "$dive" --mesh "$out/mesh.ply" --trajectory "$out/trajectory.txt" \
    --out "$out/eval.json" > /dev/null
  python3 - "$out" "$name" >> "$SUMMARY" <<'PY'
import json, sys
out, name = sys.argv[1], sys.argv[2]
e = json.load(open(out + "/eval.json"))
r = json.load(open(out + "/run.json"))
a, c, t = e["accuracy"], e["completeness"], e["trajectory"]
print(f"{name} {a['median_mm']:.2f} {a['p90_mm']:.2f} {c['fraction']:.3f} {t['ate_rmse_mm']:.2f} "
      f"{t['drift_pct']:.3f} {r['wall_s']:.1f}")
PY
done
python3 - "$SUMMARY" <<'PY'
import sys
rows = [l.split() for l in open(sys.argv[1]) if l.strip()]
print(f"{'dive':14s} {'median':>8s} {'p90':>8s} {'compl.':>7s} {'ATE':>7s} {'drift%':>7s} {'wall':>6s}")
for r in rows:
    print(f"{r[0]:14s} {r[1]:>8s} {r[2]:>8s} {r[3]:>7s} {r[4]:>7s} {r[5]:>7s} {r[6]:>6s}")
mean = lambda k: sum(float(r[k]) for r in rows) / len(rows)
print(f"{'mean':14s} {mean(1):8.2f} {mean(2):8.2f} {mean(3):7.3f} {mean(4):7.2f} {mean(5):7.3f} "
      f"{mean(6):6.1f}   (smallest completeness {min(float(r[3]) for r in rows):.3f})")
PY
