#!/usr/bin/env bash
# The capture sites' queue (issue 20) against the batch commands on the same images: frames per second of
# `hvs verify` / `hvs recognize` alone, and of `hvs site` with 1 and with 2 `hvs worker` processes behind a
# nats-server on loopback, on ../shared/data/hv_synthetic_dev (16 images; verify jobs sent 4 times each). Each
# configuration runs RUNS times (default 3); the median wall time is reported, with the site's latency from
# publish to result and the time in the worker (p50 / p99) of the median run.
#
#   bench/queue.sh [OUT_DIR] [BACKEND] [RUNS]   (OUT_DIR default build/bench-queue; BACKEND cpu or gpu;
#                                                HVS=path/to/hvs)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-build/bench-queue}"
backend="${2:-cpu}"
runs="${3:-3}"
hvs="${HVS:-build/app/hvs}"
data="${HVS_SHARED_DATA:-../shared/data}/hv_synthetic_dev"
[ -x "$hvs" ] || { echo "queue bench: $hvs not built" >&2; exit 2; }
command -v nats-server > /dev/null || [ -x /usr/sbin/nats-server ] || { echo "queue bench: no nats-server" >&2; exit 2; }
nats_bin=$(command -v nats-server || echo /usr/sbin/nats-server)
rm -rf "$out"
mkdir -p "$out"
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
printf 'max_payload: 32MB\njetstream { store_dir: "%s/nats" }\n' "$(realpath "$out")" > "$out/nats.conf"
"$nats_bin" -js -a 127.0.0.1 -p "$port" -c "$out/nats.conf" -l "$out/nats.log" &
nats_pid=$!
workers=()
cleanup() { kill "${workers[@]}" "$nats_pid" 2> /dev/null || true; }
trap cleanup EXIT
sleep 1
url="nats://127.0.0.1:$port"

now() { date +%s.%N; }
median() { sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }

start_workers() {  # N: start N workers, wait until each pulls
  local n=$1
  for i in $(seq 1 "$n"); do
    "$hvs" worker --nats "$url" --models "$data/dataset/models" --backend "$backend" --name "w$i" \
      > "$out/worker$i.log" 2>&1 &
    workers+=($!)
  done
  for i in $(seq 1 "$n"); do
    until grep -q "pulling jobs" "$out/worker$i.log"; do sleep 0.1; done
  done
}
stop_workers() { kill -TERM "${workers[@]}" 2> /dev/null || true; wait "${workers[@]}" 2> /dev/null || true; workers=(); }

# mode (verify|recognize) config (batch|1|2) frames: prints "seconds latency-line" per run
measure() {
  local mode=$1 config=$2 frames=$3 times=()
  local hyp=() rep=()
  [ "$mode" = verify ] && hyp=(--hypotheses "$data/hypotheses.csv") && rep=(--repeat 4)
  [ "$config" = batch ] || start_workers "$config"
  for r in $(seq 1 "$runs"); do
    local t0 t1 log="$out/$mode-$config-$r.log"
    t0=$(now)
    if [ "$config" = batch ]; then
      "$hvs" "$mode" --dataset "$data/dataset" "${hyp[@]}" --out "$out/$mode-batch.csv" --backend "$backend" \
        --no-progress > "$log" 2>&1
    else
      "$hvs" site --nats "$url" --site "b$r$config$mode" --dataset "$data/dataset" "${hyp[@]}" "${rep[@]}" \
        --out "$out/$mode-$config-$r.csv" --no-progress --timeout-s 300 > "$log" 2>&1
    fi
    t1=$(now)
    times+=("$(echo "$t1 - $t0" | bc -l)")
  done
  [ "$config" = batch ] || stop_workers
  local med
  med=$(printf '%s\n' "${times[@]}" | median)
  local fps
  fps=$(echo "$frames / $med" | bc -l)
  local lat=""
  if [ "$config" != batch ]; then
    for r in $(seq 1 "$runs"); do
      if [ "${times[$((r - 1))]}" = "$med" ]; then lat=$(grep -o 'latency.*' "$out/$mode-$config-$r.log" || true); fi
    done
  fi
  printf '%-9s %-9s %4d frames  median %7.2f s  %6.2f frames/s  (runs: %s)  %s\n' "$mode" "$config" "$frames" \
    "$med" "$fps" "$(printf '%.2f ' "${times[@]}")" "$lat"
}

echo "hvs queue bench: $(date -u +%Y-%m-%dT%H:%MZ), commit $(git rev-parse --short HEAD), backend $backend, $(nproc) cores"
n_images=16
measure verify batch "$n_images"
measure verify 1 $((4 * n_images))
measure verify 2 $((4 * n_images))
measure recognize batch "$n_images"
measure recognize 1 "$n_images"
measure recognize 2 "$n_images"
