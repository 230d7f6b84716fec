#!/usr/bin/env bash
# The demo on a fresh Debian 12 machine: packages, build, then verify the bundled tape-dispenser scene: a
# synthetic Kinect-like RGB-D frame (assets/demo, made by `hvs synth`) and eleven hypotheses, four true and
# seven decoys (two of them duplicates that only the scene search rejects). Output in out/demo/: results.csv
# (the best scene, BOP19 format), report.json (every hypothesis with its evidence, verdict and marginal, the
# scene), 000001_000001_overlay.png, 000001_000001_depth_error.png and 000001_000001_scene.glb (the verified
# scene for any glTF viewer); then `hvs recognize` on the same scene without hypotheses.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
BUILD_DIR=${BUILD_DIR:-build}
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build "$BUILD_DIR" -j"$(nproc)" --target hvs
OUT=${OUT:-out/demo}
"$BUILD_DIR/app/hvs" verify --dataset assets/demo --hypotheses assets/demo/hypotheses.csv \
  --out "$OUT/results.csv" --report "$OUT/report.json" --overlays "$OUT" --export-glb "$OUT"
# Recognition without hypotheses: change detection against the demo's before frame (the empty table), ICP / PPF
# candidates for every segment and model, the scene search; recognized.csv, recognize_report.json, recognize/.
"$BUILD_DIR/app/hvs" recognize --dataset assets/demo --out "$OUT/recognized.csv" \
  --report "$OUT/recognize_report.json" --overlays "$OUT/recognize"
echo "demo: results in $OUT"
ls -1 "$OUT"
