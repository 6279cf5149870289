#!/usr/bin/env bash
# Whole `reefmesh run` on a 1280x720 30 fps synthetic stereo dive (not a test; see docs/run.md):
#   1. wall time against the video duration on 2 threads (goal >= 2x real time),
#   2. speed-up from 1 to 2 threads (goal >= 1.7x),
#   3. peak RSS of a 5x longer dive against the short one (goal within 10%, issue 7: plus the
#      map's growth), for two long dives: the same chapter joined 5 times (`long2`: at each join
#      the camera jumps back to the start) and a dive rendered 5x longer (`true5x`).
# The dives (`reefmesh synth --preset clear`, right offset 0 so that joined chapters stay in step)
# are rendered once and cached in WORK (the 5x longer one takes about 7 minutes). The machine may be shared: the load average is printed
# next to every figure.
# Usage: benchmarks/run_benchmark.sh [path/to/reefmesh] [work dir]   (env DURATION_S, default 6;
#   env SET="key=value ..." passes each as --set to every run, e.g. SET=features.sift.upsample=false;
#   env REPEAT=N runs the three N times in turn and reports each one's fastest wall time and its
#   median peak RSS: on a shared machine one run's timing can be off by 2x)
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=$(realpath "${1:-build/bin/reefmesh}")
WORK=${2:-/tmp/reefmesh_run_benchmark}
DURATION_S=${DURATION_S:-6}
DIVE=$WORK/dive_${DURATION_S}s
DIVE5=$WORK/dive_$((5 * DURATION_S))s
mkdir -p "$WORK"
for d in "$DIVE:$DURATION_S" "$DIVE5:$((5 * DURATION_S))"; do
  dir=${d%%:*} seconds=${d##*:}
  if [[ ! -f $dir/right.mp4 ]]; then
    echo "rendering $dir (1280x720, $seconds s; slow, cached for later runs)"
    "$BIN" synth --preset clear --seed 1 --duration "$seconds" --set right_offset_frames=0 \
      --out "$dir" > "$WORK/synth_$seconds.log" 2>&1
  fi
done

# run <name> <threads> <left/right chapter list> [dive dir]: one whole run, prints wall,
# real-time factor, peak RSS (run.json and /usr/bin/time -v) and the 1-minute load average at the
# start.
run() {
  local name=$1 threads=$2 chapters=$3 dive=${4:-$DIVE}
  local out=$WORK/out_$name.$round
  rm -rf "$out"
  local load
  load=$(cut -d' ' -f1 /proc/loadavg)
  local sets=()
  for kv in ${SET:-}; do sets+=(--set "$kv"); done
  /usr/bin/time -v "$BIN" run --left "$chapters" --right "${chapters//left/right}" \
    --calib "$dive/calib.yaml" --out "$out" --threads "$threads" "${sets[@]}" > "$WORK/$name.log" 2> "$WORK/$name.time"
  python3 - "$out/run.json" "$WORK/$name.time" "$name" "$threads" "$load" <<'PY'
import json, re, sys
r = json.load(open(sys.argv[1]))
t = open(sys.argv[2]).read()
rss_kb = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", t).group(1))
print(f"{sys.argv[3]:6s} threads {sys.argv[4]}  video {r['video']['duration_s']:.1f} s  "
      f"wall {r['wall_s']:.1f} s  real-time factor {r['real_time_factor']:.2f}x  "
      f"pairs {r['counts']['pairs']}  peak RSS {r['peak_rss_mb']:.0f} MB (time -v {rss_kb / 1024:.0f} MB)  "
      f"load {sys.argv[5]}")
PY
}

short=$DIVE/left.mp4
long=$short,$short,$short,$short,$short
REPEAT=${REPEAT:-1}
for ((round = 1; round <= REPEAT; ++round)); do
  run short2 2 "$short"
  run short1 1 "$short"
  run long2 2 "$long"
  run true5x 2 "$DIVE5/left.mp4" "$DIVE5"
done
python3 - "$WORK" "$REPEAT" <<'PY'
import json, statistics, sys
w, repeat = sys.argv[1], int(sys.argv[2])
j = {}
for n in ("short1", "short2", "long2", "true5x"):
    runs = [json.load(open(f"{w}/out_{n}.{r}/run.json")) for r in range(1, repeat + 1)]
    best = dict(min(runs, key=lambda r: r["wall_s"]))
    best["peak_rss_mb"] = statistics.median(r["peak_rss_mb"] for r in runs)
    j[n] = best
if repeat > 1:
    print(f"over {repeat} rounds: fastest wall per run, median peak RSS")
print(f"speed-up 1 -> 2 threads: {j['short1']['wall_s'] / j['short2']['wall_s']:.2f}x (goal >= 1.7x)")
print(f"real time on 2 threads: {j['short2']['real_time_factor']:.2f}x (goal >= 2x)")
for n, what in (("long2", "joined 5x"), ("true5x", "rendered 5x")):
    print(f"peak RSS {what} / short: {j[n]['peak_rss_mb'] / j['short2']['peak_rss_mb']:.3f} (goal <= 1.10)")
    # Issue 7's form of the goal: within 10 % of the short run's peak plus the map's growth.
    growth_mb = (j[n]['map']['map_bytes'] - j['short2']['map']['map_bytes']) / 2**20
    bound_mb = 1.10 * j['short2']['peak_rss_mb'] + growth_mb
    print(f"peak RSS {what} {j[n]['peak_rss_mb']:.0f} MB against 1.10 x short + map growth "
          f"{growth_mb:.0f} MB = {bound_mb:.0f} MB: {'within' if j[n]['peak_rss_mb'] <= bound_mb else 'over'}")
PY
