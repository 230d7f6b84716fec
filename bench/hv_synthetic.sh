#!/usr/bin/env bash
# The labelled development benchmark ../shared/data/hv_synthetic_dev (its README): runs `hvs verify` over its 304
# hypotheses and `hvs recognize` on its 16 scenes (with their before frames), then scores both
# (bench/eval_hv_synthetic.cpp): precision, recall, F1 and the reasons of the misses; recall, precision, per-model
# recall and the time per image.
#
#   bench/hv_synthetic.sh [OUT_DIR] [BACKEND]     (OUT_DIR default build/bench-hv-synthetic; BACKEND cpu or gpu;
#                                                  HVS=path/to/hvs, EVAL=path/to/eval_hv_synthetic)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-build/bench-hv-synthetic}"
backend="${2:-cpu}"
hvs="${HVS:-build/app/hvs}"
eval_bin="${EVAL:-build/bench/eval_hv_synthetic}"
data="${HVS_SHARED_DATA:-../shared/data}/hv_synthetic_dev"
mkdir -p "$out"
for b in "$hvs" "$eval_bin"; do [ -x "$b" ] || { echo "hv_synthetic: $b not built" >&2; exit 2; }; done
"$hvs" verify --dataset "$data/dataset" --hypotheses "$data/hypotheses.csv" --out "$out/verify.csv" \
  --report "$out/verify.json" --backend "$backend" --no-progress > "$out/verify.log" 2>&1 || true
"$eval_bin" verify "$data" "$out/verify.json"
echo
"$hvs" recognize --dataset "$data/dataset" --out "$out/recognize.csv" --report "$out/recognize.json" \
  --backend "$backend" --no-progress > "$out/recognize.log" 2>&1 || true
"$eval_bin" recognize "$data" "$out/recognize.csv" "$out/recognize.json"
