#!/usr/bin/env bash
# The main job: installs what is missing, builds, and runs `handtrack demo` on its built-in
# defaults. Arguments are passed to `handtrack demo` (see `handtrack demo --help`).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/build.sh
exec "${HANDTRACK_BUILD_DIR:-build}/src/app/handtrack" demo "$@"
