#!/usr/bin/env bash
# Issue 5's whole-recognize target: five objects apart on a table, 640 x 480, eight models, on this machine's
# cores. Makes the scene (bench/make_recognize_scene.py, then `hvs synth --table`), runs `hvs recognize` on it
# RUNS times (default 5) with the CPU backend, and prints each run's per-image time and parts, their medians,
# and every recognised object against the ground truth.
#
#   bench/recognize_scene.sh [OUT_DIR] [RUNS]      (OUT_DIR default build/bench-recognize; HVS=path/to/hvs)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-build/bench-recognize}"
runs="${2:-5}"
hvs="${HVS:-build/app/hvs}"
[ -x "$hvs" ] || { echo "recognize_scene: $hvs not built (cmake --build build --target hvs)" >&2; exit 2; }
python3 bench/make_recognize_scene.py "$out" --shared ../shared
"$hvs" synth --dataset "$out" --table >/dev/null
for k in $(seq "$runs"); do
  "$hvs" recognize --dataset "$out" --out "$out/results.csv" --report "$out/report_$k.json" --backend cpu --no-progress \
    >/dev/null
done
python3 - "$out" "$runs" <<'EOF'
import json, math, statistics, sys
out, runs = sys.argv[1], int(sys.argv[2])
rows = []
for k in range(1, runs + 1):
    r = json.load(open(f"{out}/report_{k}.json"))
    im = r["images"][0]
    t = im["timing"]
    rows.append((im["time_s"], t["segment_s"], t["candidates_s"], t["verify_s"], r["summary"]["models_s"]))
    print(f"run {k}: {im['time_s']:.2f} s per image (segmentation {t['segment_s']:.2f}, candidates "
          f"{t['candidates_s']:.2f}, verification {t['verify_s']:.2f}); model preparation {r['summary']['models_s']:.2f} s")
med = [statistics.median(c) for c in zip(*rows)]
print(f"median of {runs}: {med[0]:.2f} s per image (segmentation {med[1]:.2f}, candidates {med[2]:.2f}, "
      f"verification {med[3]:.2f}); model preparation {med[4]:.2f} s, once per run")
gt = json.load(open(f"{out}/test/000001/scene_gt.json"))["1"]
def ang(a, b):
    tr = sum(a[3 * i + k] * b[3 * i + k] for i in range(3) for k in range(3))
    return math.degrees(math.acos(max(-1.0, min(1.0, (tr - 1) / 2))))
found = set()
for o in im["objects"]:
    g = [x for x in gt if x["obj_id"] == o["obj_id"]]
    if not g:
        print(f"  obj {o['obj_id']}: not in the scene")
        continue
    found.add(o["obj_id"])
    print(f"  obj {o['obj_id']}: {math.dist(o['cam_t_m2c'], g[0]['cam_t_m2c']):.1f} mm, "
          f"{ang(o['cam_R_m2c'], g[0]['cam_R_m2c']):.1f} deg from the ground truth")
print(f"{len(found)} of {len(gt)} objects found, {len(im['objects']) - len(found)} reported that are not there")
EOF
