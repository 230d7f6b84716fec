#!/usr/bin/env bash
# Builds the libFuzzer targets of fuzz/ (clang, ASan + UBSan, build-fuzz/, hvs::core only) and runs each for a
# bounded time: first the kept regression inputs of fuzz/regressions/<target>/, then fuzzing from the seeds
# (fuzz/seeds/ and those fuzz/make_seeds.py makes from ../shared/data) with the target's dictionary.
# Exits non-zero on any crash, leak, timeout, out-of-memory or sanitizer report; the input that caused it is
# in build-fuzz/artifacts/<target>/.
#
#   scripts/fuzz.sh [SECONDS_PER_TARGET]     (default 30)
# Environment: FUZZ_TARGETS="fuzz_ply fuzz_pcd" runs only those; FUZZ_ARGS adds libFuzzer flags (e.g.
# "-max_len=8192 -runs=1000000"); HVS_LOCK=/tmp/hvs-build.lock takes that lock around each build and run.
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_PER_TARGET=${1:-30}
BUILD_DIR=${FUZZ_BUILD_DIR:-build-fuzz}
ALL_TARGETS="fuzz_gltf fuzz_ply fuzz_pcd fuzz_bop_json fuzz_bop_csv fuzz_png fuzz_convert"
TARGETS=${FUZZ_TARGETS:-$ALL_TARGETS}
locked() { if [ -n "${HVS_LOCK:-}" ]; then flock "$HVS_LOCK" "$@"; else "$@"; fi; }

bash scripts/setup.sh
locked env CC=clang CXX=clang++ cmake -S . -B "$BUILD_DIR" -G Ninja -DHVS_FUZZ=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
locked cmake --build "$BUILD_DIR" -j"$(nproc)" --target $TARGETS

DATA=$(cmake -L -N "$BUILD_DIR" | sed -n 's/^HVS_SHARED_DATA:PATH=//p')
rm -rf "$BUILD_DIR/seeds"
if [ -d "$DATA" ]; then python3 fuzz/make_seeds.py "$DATA" "$BUILD_DIR/seeds"; else echo "fuzz: no shared data at $DATA; hand-made seeds only" >&2; fi

declare -A DICT=([fuzz_gltf]=gltf [fuzz_ply]=ply [fuzz_pcd]=pcd [fuzz_bop_json]=bop_json [fuzz_bop_csv]=bop_csv [fuzz_png]=png [fuzz_convert]=convert)
# -close_fd_mask=2: the decoders' own chatter on stderr (libpng) is dropped; sanitizer reports still reach the log.
COMMON=(-rss_limit_mb=2048 -timeout=10 -print_final_stats=1 -close_fd_mask=2)
# UBSan findings abort (the targets are built with -fno-sanitize-recover=undefined); print a stack for them.
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:allocator_may_return_null=1}
status=0
summary=()
for t in $TARGETS; do
  bin="$BUILD_DIR/fuzz/$t"
  art="$BUILD_DIR/artifacts/$t/"
  corpus="$BUILD_DIR/corpus/$t"
  mkdir -p "$art" "$corpus"
  # 1. Regression inputs: every one must now pass.
  shopt -s nullglob
  regs=(fuzz/regressions/"$t"/*)
  shopt -u nullglob
  if ((${#regs[@]})); then
    if ! locked "$bin" "${COMMON[@]}" "${regs[@]}" >"$BUILD_DIR/$t.regressions.log" 2>&1; then
      echo "fuzz: $t FAILS on a regression input (log: $BUILD_DIR/$t.regressions.log)" >&2
      tail -40 "$BUILD_DIR/$t.regressions.log" >&2
      status=1
      continue
    fi
  fi
  # 2. Fuzzing. The first corpus folder collects what libFuzzer finds (build-fuzz/corpus; resumes next time).
  dirs=("$corpus")
  for d in "fuzz/seeds/$t" "$BUILD_DIR/seeds/$t"; do [ -d "$d" ] && dirs+=("$d"); done
  log="$BUILD_DIR/$t.log"
  # shellcheck disable=SC2086
  if locked "$bin" "${dirs[@]}" -dict="fuzz/dict/${DICT[$t]}.dict" -max_total_time="$SECONDS_PER_TARGET" \
       -artifact_prefix="$art" "${COMMON[@]}" ${FUZZ_ARGS:-} >"$log" 2>&1; then
    result=ok
  else
    result=FAILED
    status=1
    echo "fuzz: $t FAILED (log: $log; input in $art)" >&2
    grep -E "ERROR|runtime error|SUMMARY|Test unit written" "$log" | head -20 >&2 || true
  fi
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  speed=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
  cov=$(grep -oE "cov: [0-9]+ ft: [0-9]+" "$log" | tail -1)
  summary+=("$(printf '%-14s %-6s %10s execs %7s exec/s  %s  corpus %s' "$t" "$result" "${execs:-?}" "${speed:-?}" \
    "${cov:-?}" "$(ls "$corpus" | wc -l)")")
done
printf '%s\n' "${summary[@]}"
exit $status
