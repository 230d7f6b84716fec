#!/usr/bin/env bash
# The whole test suite under AddressSanitizer + UndefinedBehaviorSanitizer: builds everything but the
# benchmarks in build-asan/ (GCC, -fsanitize=address,undefined, UB fatal) and runs ctest there. Any ASan, LSan
# or UBSan report fails the test that triggers it, and so this script. Suppressions (only for third-party code
# we do not build: the Vulkan loader, lavapipe/Mesa/LLVM, the validation layer) are in scripts/sanitizers/.
# Environment: HVS_LOCK=/tmp/hvs-build.lock takes that lock around the build and the test run;
# ASAN_BUILD_DIR (default build-asan); while working on one part, ASAN_TARGETS builds only those targets and
# CTEST_ARGS adds ctest arguments (e.g. ASAN_TARGETS="test_core_ply" CTEST_ARGS="-R CorePly"); CI sets neither.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
BUILD_DIR=${ASAN_BUILD_DIR:-build-asan}
locked() { if [ -n "${HVS_LOCK:-}" ]; then flock "$HVS_LOCK" "$@"; else "$@"; fi; }

# EIGEN_MALLOC_ALREADY_ALIGNED=1: under __SANITIZE_ADDRESS__ Eigen switches to its own aligned malloc (a pointer
# stored before the block), while libpcl, built without ASan, uses plain malloc; a PCL point vector allocated on
# one side and freed on the other then reads "out of bounds" (a false heap-buffer-overflow in
# handmade_aligned_free). glibc and ASan both return 16-byte aligned blocks, which is all Eigen needs here
# (EIGEN_MAX_ALIGN_BYTES 16, no AVX), and UBSan's alignment check would report it otherwise.
SAN="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -DEIGEN_MALLOC_ALREADY_ALIGNED=1"
# The options apply to the build too: gtest_discover_tests runs every test binary while building.
SUPP="$PWD/scripts/sanitizers"
export ASAN_OPTIONS="detect_leaks=1:halt_on_error=1:detect_stack_use_after_return=0:strict_init_order=1"
export LSAN_OPTIONS="suppressions=$SUPP/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="suppressions=$SUPP/ubsan.supp:print_stacktrace=1:halt_on_error=1"

# -O1 -g1 (line tables only) instead of RelWithDebInfo's -O2 -g: the build is what CI waits for, and ASan's
# reports need only function names and lines. NDEBUG stays, as in the build the tests normally run.
OPT="-O1 -g1 -DNDEBUG"
locked cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DHVS_BUILD_BENCH=OFF \
  -DCMAKE_C_FLAGS_RELWITHDEBINFO="$OPT" -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="$OPT" \
  -DCMAKE_C_FLAGS="$SAN" -DCMAKE_CXX_FLAGS="$SAN" \
  -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=address,undefined" >/dev/null
# shellcheck disable=SC2086
locked cmake --build "$BUILD_DIR" -j"$(nproc)" ${ASAN_TARGETS:+--target $ASAN_TARGETS}
cd "$BUILD_DIR"
# lavapipe keeps 112 bytes (two callocs) reachable only from its own globals; the Vulkan loader dlclose()s it at
# vkDestroyInstance, so LeakSanitizer sees them as leaked from an "<unknown module>" that no suppression can name.
# Preloading the driver keeps it mapped (the memory stays reachable: no report, nothing suppressed). Only the
# driver is preloaded, not the ASan runtime, so ctest, sh and other uninstrumented processes run as usual;
# verify_asan_link_order=0 lets the instrumented ones start with the driver ahead of libasan.
LVP=$(ls /usr/lib/*/libvulkan_lvp.so 2>/dev/null | head -1 || true)
if [ -n "$LVP" ]; then
  export LD_PRELOAD="$LVP"
  export ASAN_OPTIONS="$ASAN_OPTIONS:verify_asan_link_order=0"
fi
# shellcheck disable=SC2086
locked ctest --output-on-failure -j"$(nproc)" --timeout 1800 ${CTEST_ARGS:-}
