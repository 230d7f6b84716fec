#!/usr/bin/env bash
# The whole test suite under AddressSanitizer + UndefinedBehaviorSanitizer: builds everything but the
# benchmarks in build-asan/ (GCC, -fsanitize=address,undefined, UB fatal) and runs ctest there. Any ASan, LSan
# or UBSan report fails the test that triggers it, and so this script. Suppressions (only for third-party code
# we do not build: the Vulkan loader, lavapipe/Mesa/LLVM, the validation layer) are in scripts/sanitizers/.
# Environment: HVS_LOCK=/tmp/hvs-build.lock takes that lock around the build and the test run;
# ASAN_BUILD_DIR (default build-asan); CTEST_ARGS adds ctest arguments (e.g. "-R core").
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
BUILD_DIR=${ASAN_BUILD_DIR:-build-asan}
locked() { if [ -n "${HVS_LOCK:-}" ]; then flock "$HVS_LOCK" "$@"; else "$@"; fi; }

SAN="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
# The options apply to the build too: gtest_discover_tests runs every test binary while building.
SUPP="$PWD/scripts/sanitizers"
export ASAN_OPTIONS="detect_leaks=1:halt_on_error=1:detect_stack_use_after_return=0:strict_init_order=1"
export LSAN_OPTIONS="suppressions=$SUPP/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="suppressions=$SUPP/ubsan.supp:print_stacktrace=1:halt_on_error=1"

locked cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DHVS_BUILD_BENCH=OFF \
  -DCMAKE_C_FLAGS="$SAN" -DCMAKE_CXX_FLAGS="$SAN" \
  -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=address,undefined" >/dev/null
locked cmake --build "$BUILD_DIR" -j"$(nproc)"
cd "$BUILD_DIR"
# shellcheck disable=SC2086
locked ctest --output-on-failure -j"$(nproc)" --timeout 1800 ${CTEST_ARGS:-}
