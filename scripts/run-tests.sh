#!/usr/bin/env bash
# The whole test suite: installs what is missing, builds, and runs every test with CTest.
# GPU tests run on lavapipe (or any Vulkan device) under VK_LAYER_KHRONOS_validation; with
# HANDTRACK_REQUIRE_VULKAN=1 (the default here) a missing Vulkan device fails them instead of
# skipping them, so a green run always means the shaders were checked.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/build.sh "$@"
export HANDTRACK_REQUIRE_VULKAN="${HANDTRACK_REQUIRE_VULKAN:-1}"
ctest --test-dir "${HANDTRACK_BUILD_DIR:-build}" --output-on-failure -j"$(nproc)"
