#!/usr/bin/env bash
# The demo on a fresh Debian 12 machine: packages, build, then render the bundled tape-dispenser scene.
# Output: out/demo/*_depth.png (uint16 mm), *_color.png, *_depth_vis.png.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
BUILD_DIR=${BUILD_DIR:-build}
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build "$BUILD_DIR" -j"$(nproc)" --target hvs
OUT=${OUT:-out/demo}
"$BUILD_DIR/app/hvs" render --dataset assets/demo --hypotheses assets/demo/hypotheses.csv --out "$OUT"
echo "demo: images in $OUT"
ls -1 "$OUT"
