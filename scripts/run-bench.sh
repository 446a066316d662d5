#!/usr/bin/env bash
# Builds and runs every benchmark; one JSON file per benchmark in build/bench-results/.
# Extra arguments go to each benchmark binary (e.g. --benchmark_filter=Vulkan).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/build.sh
BUILD_DIR="${HANDTRACK_BUILD_DIR:-build}"
mkdir -p "$BUILD_DIR/bench-results"
for bench in "$BUILD_DIR"/bench/*_bench; do
  name="$(basename "$bench")"
  "$bench" --benchmark_out="$BUILD_DIR/bench-results/$name.json" --benchmark_out_format=json "$@"
done
echo "JSON results in $BUILD_DIR/bench-results/"
