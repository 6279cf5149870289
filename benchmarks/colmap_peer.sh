#!/usr/bin/env bash
# The peer to beat (issue 7): COLMAP 3.8 on CPU against `reefmesh run` on the same synthetic dive,
# both scored by `reefmesh eval` against the dive's ground truth (not a test; see docs/map.md).
#
# COLMAP gets the stereo pairs `reefmesh extract` selects (as recorded, distorted), the true
# intrinsics of each camera (FULL_OPENCV, fixed in bundle adjustment), sequential matching (images
# named so that a pair's left and right image are neighbours) and the incremental mapper. Its
# model is put in reefmesh's frame (left camera of the first pair) and scaled so that the median
# distance between the two camera centres of a pair equals the calibrated baseline; its sparse
# points are scored as the "mesh" (eval reads vertices; faces are not needed) and its left
# cameras as the trajectory. Timing: /usr/bin/time of each COLMAP step and of `reefmesh run`.
#
# Usage: benchmarks/colmap_peer.sh DIVE_DIR [WORK_DIR] [path/to/reefmesh]
#   DIVE_DIR: a `reefmesh synth` dive (left.mp4, right.mp4, calib.yaml, ground truth), e.g.
#   `reefmesh synth --preset clear --duration 20 --out /tmp/d20` (1280x720, as in the issue).
# Needs the Debian package colmap (3.8).
set -euo pipefail
cd "$(dirname "$0")/.."
DIVE=$(realpath "$1")
WORK=${2:-/tmp/reefmesh_colmap_peer}
BIN=$(realpath "${3:-build/bin/reefmesh}")
command -v colmap > /dev/null || { echo "colmap not found: apt-get install colmap" >&2; exit 1; }
mkdir -p "$WORK"
LOG=$WORK/times.txt
: > "$LOG"
timed() {  # timed NAME COMMAND...: runs it, appends "NAME wall_s cpu_s max_rss_kb" to $LOG
  local name=$1
  shift
  /usr/bin/time -f "$name %e %U %S %M" -a -o "$LOG" "$@" > "$WORK/$name.log" 2>&1
}

# reefmesh on the whole dive.
rm -rf "$WORK/reefmesh"
timed reefmesh_run "$BIN" run --left "$DIVE/left.mp4" --right "$DIVE/right.mp4" \
  --calib "$DIVE/calib.yaml" --out "$WORK/reefmesh"
"$BIN" eval --gt "$DIVE" --mesh "$WORK/reefmesh/mesh.ply" \
  --trajectory "$WORK/reefmesh/trajectory.txt" --out "$WORK/eval_reefmesh.json" > /dev/null

# COLMAP's input: the selected pairs, left and right interleaved by name.
rm -rf "$WORK/extract" "$WORK/colmap"
"$BIN" extract --left "$DIVE/left.mp4" --right "$DIVE/right.mp4" --calib "$DIVE/calib.yaml" \
  --out "$WORK/extract" > "$WORK/extract.log" 2>&1
C=$WORK/colmap
mkdir -p "$C/images" "$C/sparse" "$C/text"
: > "$C/left.txt"
: > "$C/right.txt"
for f in "$WORK"/extract/pairs/*_left.png; do
  i=$(basename "$f" _left.png)
  n=$(printf "%05d" "$i")
  ln -s "$f" "$C/images/${n}_0left.png"
  ln -s "$WORK/extract/pairs/${i}_right.png" "$C/images/${n}_1right.png"
  echo "${n}_0left.png" >> "$C/left.txt"
  echo "${n}_1right.png" >> "$C/right.txt"
done
read -r LEFT_PARAMS RIGHT_PARAMS BASELINE < <(python3 - "$DIVE/calib.yaml" <<'PY'
import re, sys
text = open(sys.argv[1]).read()
def mat(name):
    m = re.search(name + r": !!opencv-matrix.*?data: \[([^\]]*)\]", text, re.S)
    return [float(v) for v in m.group(1).replace("\n", " ").split(",")]
def params(k, d):
    d = (d + [0.0] * 8)[:8]  # k1 k2 p1 p2 k3 k4 k5 k6
    return ",".join(repr(v) for v in [k[0], k[4], k[2], k[5]] + d)  # fx fy cx cy k1 ... k6
t = mat("T")
print(params(mat("K1"), mat("D1")), params(mat("K2"), mat("D2")), sum(v * v for v in t) ** 0.5)
PY
)
for side in left right; do
  params=$LEFT_PARAMS
  [[ $side == right ]] && params=$RIGHT_PARAMS
  timed "colmap_features_$side" colmap feature_extractor --database_path "$C/db.db" \
    --image_path "$C/images" --image_list_path "$C/$side.txt" \
    --ImageReader.camera_model FULL_OPENCV --ImageReader.single_camera 1 \
    --ImageReader.camera_params "$params" --SiftExtraction.use_gpu 0
done
timed colmap_matching colmap sequential_matcher --database_path "$C/db.db" \
  --SiftMatching.use_gpu 0
timed colmap_mapper colmap mapper --database_path "$C/db.db" --image_path "$C/images" \
  --output_path "$C/sparse" --Mapper.ba_refine_focal_length 0 \
  --Mapper.ba_refine_principal_point 0 --Mapper.ba_refine_extra_params 0
colmap model_converter --input_path "$C/sparse/0" --output_path "$C/text" --output_type TXT \
  > /dev/null 2>&1

# The model in reefmesh's frame, metric: points.ply and trajectory.txt.
python3 - "$C/text" "$WORK/extract/pairs.csv" "$BASELINE" "$C" <<'PY'
import csv, math, statistics, sys
text, pairs_csv, baseline, out = sys.argv[1], sys.argv[2], float(sys.argv[3]), sys.argv[4]
def rot(qw, qx, qy, qz):
    return [[1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)],
            [2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)],
            [2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)]]
def mul(a, b): return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
def tr(a): return [[a[j][i] for j in range(3)] for i in range(3)]
def app(a, v): return [sum(a[i][k] * v[k] for k in range(3)) for i in range(3)]
def quat(r):  # rotation matrix -> (qx, qy, qz, qw)
    t = r[0][0] + r[1][1] + r[2][2]
    if t > 0:
        s = 0.5 / math.sqrt(t + 1)
        return ((r[2][1] - r[1][2]) * s, (r[0][2] - r[2][0]) * s, (r[1][0] - r[0][1]) * s, 0.25 / s)
    i = max(range(3), key=lambda k: r[k][k])
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2 * math.sqrt(1 + r[i][i] - r[j][j] - r[k][k])
    q = [0.0] * 3
    q[i] = 0.25 * s
    q[j] = (r[j][i] + r[i][j]) / s
    q[k] = (r[k][i] + r[i][k]) / s
    return (q[0], q[1], q[2], (r[k][j] - r[j][k]) / s)
images = {}
lines = [l for l in open(f"{text}/images.txt") if not l.startswith("#")]
for l in lines[0::2]:
    f = l.split()
    r = rot(*map(float, f[1:5]))
    t = list(map(float, f[5:8]))
    images[f[9]] = (r, t, [-v for v in app(tr(r), t)])  # cam_from_world R, t; centre
rows = {int(r["pair_index"]): r for r in csv.DictReader(open(pairs_csv))}
lefts = sorted(n for n in images if n.endswith("_0left.png"))
gaps = [math.dist(images[n][2], images[n.replace("_0left", "_1right")][2])
        for n in lefts if n.replace("_0left", "_1right") in images]
scale = baseline / statistics.median(gaps)
r0, t0, _ = images[lefts[0]]
def to_ref(x): return [scale * v for v in [a + b for a, b in zip(app(r0, x), t0)]]
with open(f"{out}/trajectory.txt", "w") as f:
    for n in lefts:
        r, _, c = images[n]
        row = rows[int(n[:5])]
        q = quat(mul(r0, tr(r)))
        p = to_ref(c)
        f.write(f"{row['left_frame']} {row['left_time_s']} {p[0]:.9f} {p[1]:.9f} {p[2]:.9f} "
                f"{q[0]:.12f} {q[1]:.12f} {q[2]:.12f} {q[3]:.12f}\n")
points = [to_ref(list(map(float, l.split()[1:4])))
          for l in open(f"{text}/points3D.txt") if not l.startswith("#")]
with open(f"{out}/points.ply", "w") as f:
    f.write(f"ply\nformat ascii 1.0\nelement vertex {len(points)}\n"
            "property float x\nproperty float y\nproperty float z\nend_header\n")
    for p in points:
        f.write(f"{p[0]:.6f} {p[1]:.6f} {p[2]:.6f}\n")
print(f"colmap: {len(images)} of {2 * len(rows)} images registered, {len(points)} points, "
      f"scale {scale:.6g} m per model unit (from {len(gaps)} pairs)")
PY
"$BIN" eval --gt "$DIVE" --mesh "$C/points.ply" --trajectory "$C/trajectory.txt" \
  --out "$WORK/eval_colmap.json" > /dev/null

python3 - "$WORK" <<'PY'
import json, sys
w = sys.argv[1]
times = {}
for line in open(f"{w}/times.txt"):
    f = line.split()
    if len(f) == 5 and f[1].replace(".", "").isdigit():
        times[f[0]] = (float(f[1]), float(f[2]) + float(f[3]), int(f[4]) / 1024)
colmap_wall = sum(v[0] for k, v in times.items() if k.startswith("colmap"))
print("step wall_s cpu_s max_rss_mb")
for k, v in times.items():
    print(f"{k} {v[0]:.1f} {v[1]:.1f} {v[2]:.0f}")
print(f"colmap total wall {colmap_wall:.1f} s")
print("method median_mm p90_mm completeness ATE_mm drift_%")
for name in ("reefmesh", "colmap"):
    e = json.load(open(f"{w}/eval_{name}.json"))
    a, c, t = e["accuracy"], e["completeness"], e.get("trajectory", {})
    print(name, f"{a['median_mm']:.2f}", f"{a['p90_mm']:.2f}", f"{c['fraction']:.3f}",
          f"{t.get('ate_rmse_mm', float('nan')):.2f}", f"{t.get('drift_pct', float('nan')):.3f}")
PY
