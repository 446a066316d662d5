#!/usr/bin/env bash
# Installs the Debian 12 packages handtrack builds and tests with. Idempotent: when every package
# is already installed it only runs dpkg-query and exits, without touching the network.
# With --fuzz, also what scripts/run-fuzzers.sh needs: clang and its libFuzzer runtime.
set -euo pipefail

PACKAGES=(
  build-essential cmake pkg-config
  libeigen3-dev
  libopencv-dev
  libvulkan-dev mesa-vulkan-drivers vulkan-validationlayers glslang-tools vulkan-tools
  libflann-dev liblz4-dev
  libaravis-dev libusb-1.0-0-dev aravis-tools
  libgtest-dev libgmock-dev libbenchmark-dev
  libcli11-dev nlohmann-json3-dev
  # tests only: a virtual X display for the live overlay window
  xvfb
)
if [ "${1:-}" = "--fuzz" ]; then
  # libclang-rt-14-dev holds libclang_rt.fuzzer (-fsanitize=fuzzer) and the sanitizer runtimes.
  PACKAGES+=(clang-14 libclang-rt-14-dev)
fi

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "install-deps: installing ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
