#!/usr/bin/env bash
# Wall time of `reefmesh pair` on the 1280x720 FLSea pair: the whole process, and stats.json's
# total (reading the images to writing the outputs, the issue's measure: no process start-up),
# with the per-stage times from stats.json, for SIFT with the defaults (at 1280x720 the first octave
# is not upsampled: features.sift.upsample_max_mpx), always upsampled, and detection downscaled.
# Usage: benchmarks/pair_benchmark.sh [path/to/reefmesh]   (run on an idle machine)
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${1:-build/bin/reefmesh}
DATA=tests/data/flsea
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT
# Each setting is a --set of features.sift; "defaults" is none. Downscaled detection turns the 2x
# octave off, or 640x360 would fall under upsample_max_mpx and be upsampled back to full-size work.
for setting in "defaults" "upsample_max_mpx=0" "downscale=1.5 upsample=false" \
  "downscale=2 upsample=false"; do
  sets=()
  [[ $setting == defaults ]] || for kv in $setting; do sets+=(--set "features.sift.$kv"); done
  for threads in 1 2; do
    start=$(date +%s.%N)
    OPENCV_FOR_THREADS_NUM=$threads "$BIN" pair --left $DATA/flsea_01_000006_left.png \
      --right $DATA/flsea_01_000006_right.png --out "$OUT/p" "${sets[@]}" 2>/dev/null || true
    end=$(date +%s.%N)
    python3 - "$OUT/p/stats.json" "$setting" "$threads" "$start" "$end" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
t = s["time_ms"]
print(f"{sys.argv[2]:30s} threads {sys.argv[3]}  process wall {float(sys.argv[5]) - float(sys.argv[4]):.3f} s  "
      + "  ".join(f"{k} {v:.0f} ms" for k, v in t.items())
      + f"  matches {s['matches']['matched']} kept {s['matches']['after_filters']}")
PY
  done
done
