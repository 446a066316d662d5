#!/usr/bin/env bash
# The test suite under AddressSanitizer, LeakSanitizer and UndefinedBehaviorSanitizer
# (docs/sanitizers.md): installs what is missing, builds handtrack with -DHANDTRACK_SANITIZE=ON into
# its own directory (build-asan, or $HANDTRACK_SANITIZE_BUILD_DIR) and runs the tests with CTest.
# Any report fails the test that caused it: UBSan does not recover, ASan and LSan exit non-zero.
# Like scripts/run-tests.sh, GPU tests run on lavapipe under VK_LAYER_KHRONOS_validation and a
# missing Vulkan device fails them.
#
# Every test runs except the long accuracy suites listed in SLOW_UNDER_SANITIZERS, which take
# 5-10 minutes each under the sanitizers on a 2-core machine (the normal suite runs them).
# HANDTRACK_SANITIZE_ALL=1 runs those too. Extra arguments go to the CMake configure step.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR="${HANDTRACK_SANITIZE_BUILD_DIR:-build-asan}"
HANDTRACK_BUILD_DIR="$BUILD_DIR" ./scripts/build.sh -DHANDTRACK_SANITIZE=ON -DHANDTRACK_BUILD_BENCH=OFF "$@"
export HANDTRACK_REQUIRE_VULKAN="${HANDTRACK_REQUIRE_VULKAN:-1}"
SLOW_UNDER_SANITIZERS='^(Hands/HandModelFitTest\.|Replay\.RealDexter1SequencesFitWithinThreeMillimetres$|HandModelFit\.ClampsAtTheBoundsAndSaysWhich$|PoseRetrievalTest\.CoverageTestLabelsMoreFramesRight$|PoseRetrievalTest\.FreeSpaceTestLabelsMoreFramesRight$|GlobalPoseRetrievalTest\.HeldOutFramesBeatRandomEntries$)'
exclude=()
[ "${HANDTRACK_SANITIZE_ALL:-0}" = 1 ] || exclude=(-E "$SLOW_UNDER_SANITIZERS")
ctest --test-dir "$BUILD_DIR" --output-on-failure -j"$(nproc)" "${exclude[@]}"
