#!/usr/bin/env bash
# Builds the libFuzzer targets of fuzz/ with clang (ASan + UBSan) into build-fuzz/ and runs each
# for a bounded time, starting from its seeds (fuzz/corpus/<target>) and regression inputs
# (fuzz/regressions/<target>). The fuzzers work on a copy of those in a temporary folder: nothing
# is written into the repository. Exits non-zero when any target finds a crash, a sanitizer
# report, a leak, an input that takes longer than the timeout, an allocation beyond the memory
# limit, or an exception other than handtrack::Error; the inputs that did are kept in
# build-fuzz/artifacts/<target>/ (see docs/fuzzing.md for what to do with them).
#
#   HANDTRACK_FUZZ_SECONDS   run time per target (default 30)
#   HANDTRACK_FUZZ_JOBS      targets run at once (default: the number of cores)
#   HANDTRACK_FUZZ_TARGETS   space-separated subset of targets (default: every fuzz/corpus folder)
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT="$PWD"
SECONDS_PER_TARGET="${HANDTRACK_FUZZ_SECONDS:-30}"
JOBS="${HANDTRACK_FUZZ_JOBS:-$(nproc)}"
BUILD_DIR="${HANDTRACK_FUZZ_BUILD_DIR:-build-fuzz}"
if [ -n "${HANDTRACK_FUZZ_TARGETS:-}" ]; then
  read -r -a TARGETS <<< "$HANDTRACK_FUZZ_TARGETS"
else
  TARGETS=()
  for d in fuzz/corpus/*/; do TARGETS+=("$(basename "$d")"); done
fi

./scripts/install-deps.sh --fuzz

start=$SECONDS
CC=clang-14 CXX=clang++-14 cmake -S . -B "$BUILD_DIR" -DHANDTRACK_FUZZ=ON -DHANDTRACK_BUILD_TESTS=OFF \
  -DHANDTRACK_BUILD_BENCH=OFF -DCMAKE_BUILD_TYPE=RelWithDebInfo > "$BUILD_DIR.configure.log" 2>&1 ||
  { cat "$BUILD_DIR.configure.log"; exit 1; }
cmake --build "$BUILD_DIR" --target fuzzers -j"$(nproc)"
build_seconds=$((SECONDS - start))

WORK="$(mktemp -d "${TMPDIR:-/tmp}/handtrack-fuzz.XXXXXX")"
trap 'rm -rf "$WORK"' EXIT
ARTIFACTS="$ROOT/$BUILD_DIR/artifacts"
rm -rf "$ARTIFACTS"

# One target: its seeds and regressions copied into a working corpus, then libFuzzer on it.
run_target() {
  local t="$1" dir="$WORK/$1"
  mkdir -p "$dir/corpus" "$dir/artifacts"
  cp fuzz/corpus/"$t"/* "$dir/corpus/"
  local f
  for f in fuzz/regressions/"$t"/*; do
    if [ -f "$f" ]; then cp "$f" "$dir/corpus/regression-$(basename "$f")"; fi
  done
  find "$dir/corpus" -type f | wc -l > "$dir/seeds"
  local rc=0
  # -timeout: an input that takes longer is a hang. -rss_limit_mb (and the malloc limit, which
  # follows it): a file that makes a parser allocate gigabytes is a finding, not a slow run.
  # The fixtures' files (fuzz/targets.cc) go to the target's own temporary folder.
  TMPDIR="$dir" "$BUILD_DIR/fuzz/fuzz_$t" -max_total_time="$SECONDS_PER_TARGET" -timeout=10 \
    -rss_limit_mb=2048 -print_final_stats=1 -artifact_prefix="$dir/artifacts/" \
    "$dir/corpus" > "$dir/log" 2>&1 || rc=$?
  echo "$rc" > "$dir/rc"
}
export -f run_target
export WORK BUILD_DIR SECONDS_PER_TARGET

start=$SECONDS
printf '%s\n' "${TARGETS[@]}" | xargs -P "$JOBS" -I{} bash -c 'run_target "$@"' _ {}
run_seconds=$((SECONDS - start))

failed=()
printf '\n%-22s %10s %18s %16s %8s\n' target executions "seeds+regressions" "corpus after" result
for t in "${TARGETS[@]}"; do
  dir="$WORK/$t"
  runs="$(sed -n 's/^stat::number_of_executed_units: *//p' "$dir/log" | tail -n1)"
  files="$(find "$dir/corpus" -type f | wc -l)"
  bytes="$(du -sb "$dir/corpus" | cut -f1)"
  result=ok
  if [ "$(cat "$dir/rc")" != 0 ] || [ -n "$(ls -A "$dir/artifacts")" ]; then
    result=FAILED
    failed+=("$t")
  fi
  printf '%-22s %10s %18s %16s %8s\n' "$t" "${runs:-?}" "$(cat "$dir/seeds")" "$files/${bytes}B" "$result"
done
echo "build ${build_seconds} s, fuzzing ${run_seconds} s (${SECONDS_PER_TARGET} s per target, ${JOBS} at a time)"

if [ ${#failed[@]} -gt 0 ]; then
  for t in "${failed[@]}"; do
    echo
    echo "=== fuzz_$t failed; the end of its log:"
    tail -n 60 "$WORK/$t/log"
    mkdir -p "$ARTIFACTS/$t"
    cp "$WORK/$t/artifacts/"* "$ARTIFACTS/$t/" 2>/dev/null || true
    echo "=== inputs kept in $ARTIFACTS/$t (replay: $BUILD_DIR/fuzz/fuzz_$t FILE)"
  done
  exit 1
fi
