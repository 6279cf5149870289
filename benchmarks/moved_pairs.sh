#!/usr/bin/env bash
# Middlebury Venus / Teddy / Cones with the right image moved down by 0, 0.3, 0.6 and 1.0 px
# (what a calibration a little off leaves in the rectified rows), through `reefmesh study`
# (not a test; docs/pair.md, session 16). Extra arguments are passed on, e.g.
#   benchmarks/moved_pairs.sh build/bin/reefmesh /tmp/moved --set rectification.vertical_alignment.enabled=false
# env SHIFTS: the moves in pixels (default "0 0.3 0.6 1.0"). Needs python3 with OpenCV (Debian
# python3-opencv) to move the images (env PYTHON: which one).
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=$(realpath "${1:-build/bin/reefmesh}")
WORK=${2:-/tmp/reefmesh_moved_pairs}
shift $(($# < 2 ? $# : 2))
mkdir -p "$WORK"
DATA=$(realpath tests/data)
"${PYTHON:-python3}" - "$DATA" "$WORK" ${SHIFTS:-0 0.3 0.6 1.0} <<'PY'
import cv2, numpy as np, sys
data, work = sys.argv[1:3]
moves = [float(v) for v in sys.argv[3:]]
rows = ["name,left,right,calib,gt,gt_kind,gt_scale"]
for name, l, r, gt, scale in [("venus", "im2.ppm", "im6.ppm", "disp2.pgm", 8),
                              ("teddy", "imL.png", "imR.png", "disp2.png", 4),
                              ("cones", "imL.png", "imR.png", "disp2.png", 4)]:
    right = cv2.imread(f"{data}/middlebury/{name}/{r}")
    for shift in moves:
        moved = cv2.warpAffine(right, np.float32([[1, 0, 0], [0, 1, shift]]),
                               (right.shape[1], right.shape[0]), flags=cv2.INTER_CUBIC,
                               borderMode=cv2.BORDER_REFLECT)
        path = f"{work}/{name}_right_{shift}.png"
        cv2.imwrite(path, moved)
        rows.append(f"{name}_{shift},{data}/middlebury/{name}/{l},{path},"
                    f"{data}/study/{name}_calib.yaml,{data}/middlebury/{name}/{gt},disparity,{scale}")
open(f"{work}/pairs.csv", "w").write("\n".join(rows) + "\n")
PY
rm -rf "$WORK/out"
"$BIN" study --pairs "$WORK/pairs.csv" --out "$WORK/out" --enhance clahe-uniform --features sift \
  --stages filters "$@" > "$WORK/study.log" 2>&1
python3 - "$WORK/out/results.csv" <<'PY'
import csv, sys
for r in csv.DictReader(open(sys.argv[1])):
    print(f"{r['pair']:10s} points {r['points']:>5s}  within 5 % {r['within_5pct']:>6s} %  "
          f"median {r['median_depth_error_pct']} %")
PY
