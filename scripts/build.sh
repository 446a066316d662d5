#!/usr/bin/env bash
# Installs what is missing, configures and builds handtrack into build/ (Release).
# Extra arguments go to the CMake configure step, e.g. -DHANDTRACK_SANITIZE=ON.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/install-deps.sh
BUILD_DIR="${HANDTRACK_BUILD_DIR:-build}"
cmake -S . -B "$BUILD_DIR" "$@" > "$BUILD_DIR.configure.log" 2>&1 || { cat "$BUILD_DIR.configure.log"; exit 1; }
cmake --build "$BUILD_DIR" -j"$(nproc)"
