#!/usr/bin/env bash
# Wall time of the full `reefmesh study` grid (6 enhancements x 4 detectors x 3 stages) on 10
# stereo pairs of 1280x720: 8 pairs of the bundled synthetic sample dive (selected by
# `reefmesh extract`, upscaled from 960x540 by 4/3 with the calibration scaled to match, ground
# truth from the dive) and the FLSea pair as recorded and mirrored (uncalibrated, counts only).
# Goal: <= 60 s wall on 2 cores. Prints the load average too: the study shares the machine.
# Usage: benchmarks/study_benchmark.sh [path/to/reefmesh] [extra study flags...]
# Needs ImageMagick's `convert` to make the pairs.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${1:-build/bin/reefmesh}
shift || true
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
DIVE=$(pwd)/videos/sample

"$BIN" extract --left "$DIVE/left.mp4" --right "$DIVE/right.mp4" --calib "$DIVE/calib.yaml" \
  --out "$WORK/extract" 2>/dev/null
# The calibration at 1280x720: pixel coordinates scale about pixel centres, (u + 0.5) * s - 0.5.
python3 - "$DIVE/calib.yaml" "$WORK/calib_720p.yaml" <<'PY'
import re, sys
text = open(sys.argv[1]).read()
s = 4.0 / 3.0
def scale_k(m):
    body = m.group(2)
    nums = [float(v) for v in re.findall(r"[-+0-9.eE]+", body)]
    fx, skew, cx, _, fy, cy = nums[0], nums[1], nums[2], nums[3], nums[4], nums[5]
    k = [fx * s, skew * s, (cx + 0.5) * s - 0.5, 0.0, fy * s, (cy + 0.5) * s - 0.5, 0.0, 0.0, 1.0]
    return m.group(1) + "[ " + ", ".join(repr(v) for v in k) + " ]"
text = re.sub(r"(K[12]: !!opencv-matrix\s+rows: 3\s+cols: 3\s+dt: d\s+data: )(\[[^\]]*\])", scale_k, text)
text = re.sub(r"image_width: \d+", "image_width: 1280", text)
text = re.sub(r"image_height: \d+", "image_height: 720", text)
open(sys.argv[2], "w").write(text)
PY
echo "name,left,right,calib,gt,gt_kind,gt_scale" > "$WORK/list.csv"
# 8 pairs spread over the dive.
tail -n +2 "$WORK/extract/pairs.csv" | head -8 | while IFS=, read -r idx lf rf t sl sr ov li ri; do
  convert "$WORK/extract/$li" -resize 1280x720! "$WORK/sample_${idx}_L.png"
  convert "$WORK/extract/$ri" -resize 1280x720! "$WORK/sample_${idx}_R.png"
  echo "sample_$idx,sample_${idx}_L.png,sample_${idx}_R.png,calib_720p.yaml,$DIVE,synthetic,$lf" >> "$WORK/list.csv"
done
F=tests/data/flsea
cp $F/flsea_01_000006_left.png "$WORK/flsea_L.png"
cp $F/flsea_01_000006_right.png "$WORK/flsea_R.png"
# Mirroring both images and swapping them is again a left/right pair (disparities stay positive).
convert $F/flsea_01_000006_right.png -flop "$WORK/flsea_mirrored_L.png"
convert $F/flsea_01_000006_left.png -flop "$WORK/flsea_mirrored_R.png"
echo "flsea,flsea_L.png,flsea_R.png,,,," >> "$WORK/list.csv"
echo "flsea_mirrored,flsea_mirrored_L.png,flsea_mirrored_R.png,,,," >> "$WORK/list.csv"
echo "pairs: $(($(wc -l < "$WORK/list.csv") - 1)) (1280x720)"

echo "load average before: $(cut -d' ' -f1-3 /proc/loadavg)"
start=$(date +%s.%N)
/usr/bin/time -f "user %U s, system %S s, max RSS %M kB" "$BIN" study --pairs "$WORK/list.csv" \
  --out "$WORK/study" "$@" 2> "$WORK/study.log" || { cat "$WORK/study.log"; exit 1; }
end=$(date +%s.%N)
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
tail -n 1 "$WORK/study.log"
echo "rows: $(($(wc -l < "$WORK/study/results.csv") - 1))"
printf "study wall: %.1f s\n" "$(echo "$end - $start" | bc)"
