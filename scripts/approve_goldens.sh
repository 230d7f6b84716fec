#!/usr/bin/env bash
# Accepts the pictures the golden-image tests draw now as the new goldens (tests/golden/*.png): builds the
# golden tests, runs them with HVS_APPROVE_GOLDENS=1 (each writes its picture instead of comparing), then shows
# what changed. Look at the new pictures before committing them.
#
#   scripts/approve_goldens.sh            (BUILD_DIR=build by default)
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${BUILD_DIR:-build}
cmake --build "$BUILD_DIR" -j"$(nproc)" --target test_pipeline_pictures
HVS_APPROVE_GOLDENS=1 "$BUILD_DIR/tests/test_pipeline_pictures" --gtest_brief=1
git status --short tests/golden
echo "approve_goldens: tests/golden rewritten; check the pictures (git diff --stat tests/golden) and commit them"
