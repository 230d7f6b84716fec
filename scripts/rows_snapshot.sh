#!/usr/bin/env bash
# The result rows of `hvs verify` and `hvs recognize` on every dataset the tests use, for checking that a change
# leaves them as they were (refactors) or for seeing what it changed (quality work):
#
#   scripts/rows_snapshot.sh HVS_BINARY OUT_DIR [BACKEND]     (BACKEND: cpu, the default, or gpu)
#   diff -r OUT_BEFORE OUT_AFTER
#
# OUT_DIR/<command>_<dataset>.csv holds scene_id,im_id,obj_id,score,R,t (the time column dropped) of each run.
set -euo pipefail
HVS=$1
OUT=$2
BACKEND=${3:-cpu}
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
DATA=${HVS_SHARED_DATA:-$ROOT/../shared/data}
mkdir -p "$OUT"
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
rows() { cut -d, -f1-6 "$1" > "$2"; }
verify() {  # name dataset hypotheses [args]
  local name=$1 ds=$2 hyp=$3; shift 3
  "$HVS" verify --dataset "$ds" --hypotheses "$hyp" --out "$TMP/$name.csv" --backend "$BACKEND" --no-progress "$@" \
    > "$TMP/$name.log" 2>&1 || true
  rows "$TMP/$name.csv" "$OUT/verify_$name.csv"
}
recognize() {  # name dataset [args]
  local name=$1 ds=$2; shift 2
  "$HVS" recognize --dataset "$ds" --out "$TMP/$name.csv" --backend "$BACKEND" --no-progress "$@" \
    > "$TMP/$name.log" 2>&1 || true
  rows "$TMP/$name.csv" "$OUT/recognize_$name.csv"
}
verify demo "$ROOT/assets/demo" "$ROOT/assets/demo/hypotheses.csv"
verify demo_none "$ROOT/assets/demo" "$ROOT/assets/demo/hypotheses.csv" --search none
verify demo_estimate "$ROOT/assets/demo" "$ROOT/assets/demo/hypotheses.csv" --support estimate --clutter-weight 0.5
verify hv_synthetic_dev "$DATA/hv_synthetic_dev/dataset" "$DATA/hv_synthetic_dev/hypotheses.csv"
verify hv_synthetic_dev_none "$DATA/hv_synthetic_dev/dataset" "$DATA/hv_synthetic_dev/hypotheses.csv" --search none
recognize demo "$ROOT/assets/demo"
cp -rL "$ROOT/assets/demo" "$TMP/demo_plane" && rm -rf "$TMP/demo_plane/test/000001/depth_before"
recognize demo_plane "$TMP/demo_plane"
for ds in bop_lmo_sample ycbv_sample pcl_milk_bop; do recognize "$ds" "$DATA/$ds"; done
recognize hv_synthetic_dev "$DATA/hv_synthetic_dev/dataset"
echo "rows_snapshot: $(ls "$OUT" | wc -l) files in $OUT"
