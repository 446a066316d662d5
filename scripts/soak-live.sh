#!/usr/bin/env bash
# The live soak benchmark: `track --live` on loopback GigE Vision fakes for a long session, its
# resident memory sampled every 10 s. A session of any length must run in flat memory (the poses
# go to disk as they are tracked), so the growth after the warm-up should stay under 1 MB.
#
#   scripts/soak-live.sh [SECONDS (1800)] [FPS (50)] [OUT.json (build/bench-results/live_soak.json)]
#
# Needs a built tree (scripts/build.sh). Uses 127.0.0.200-205 only; nothing is broadcast.
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_TOTAL="${1:-1800}"
FPS="${2:-50}"
BUILD_DIR="${HANDTRACK_BUILD_DIR:-build}"
OUT="${3:-$BUILD_DIR/bench-results/live_soak.json}"
WARMUP_S=60
HANDTRACK="$BUILD_DIR/src/app/handtrack"
[ -x "$HANDTRACK" ] || { echo "soak-live: $HANDTRACK is not built (run scripts/build.sh)" >&2; exit 1; }
mkdir -p "$(dirname "$OUT")"
WORK="$(mktemp -d)"
cleanup() {
  [ -n "${TRACK_PID:-}" ] && kill "$TRACK_PID" 2>/dev/null || true
  [ -n "${SERVE_PID:-}" ] && kill "$SERVE_PID" 2>/dev/null || true
  wait 2>/dev/null || true
  rm -rf "$WORK"
}
trap cleanup EXIT

"$HANDTRACK" synth --motion fingerwave --frames 150 --seed 1 --out "$WORK/source" > /dev/null
"$HANDTRACK" serve-fake --from "$WORK/source" --rig-out "$WORK/rig.yaml" --fps "$FPS" --first-host 200 \
  > "$WORK/serve.log" 2>&1 &
SERVE_PID=$!
for _ in $(seq 200); do [ -f "$WORK/rig.yaml" ] && break; sleep 0.1; done
[ -f "$WORK/rig.yaml" ] || { cat "$WORK/serve.log" >&2; exit 1; }

"$HANDTRACK" track --live --rig "$WORK/rig.yaml" --out "$WORK/poses.csv" --stats "$WORK/stats.json" \
  --method hybrid --backend cpu --display off --model "$WORK/source/hand_model.yaml" \
  > "$WORK/track.log" 2>&1 &
TRACK_PID=$!

echo "soak-live: ${SECONDS_TOTAL} s at ${FPS} fps, RSS every 10 s" >&2
samples=()
start=$(date +%s)
while true; do
  now=$(( $(date +%s) - start ))
  rss=$(awk '/^VmRSS:/ {print $2}' "/proc/$TRACK_PID/status" 2>/dev/null || true)
  [ -n "$rss" ] || { echo "soak-live: the tracker ended early:" >&2; tail -5 "$WORK/track.log" >&2; exit 1; }
  samples+=("{\"t_s\": $now, \"rss_kb\": $rss}")
  echo "  t=${now}s rss=${rss} kB" >&2
  [ "$now" -ge "$SECONDS_TOTAL" ] && break
  sleep 10
done
kill -INT "$TRACK_PID"
status=0
wait "$TRACK_PID" || status=$?
TRACK_PID=
[ "$status" -eq 0 ] || { echo "soak-live: the tracker exited $status after SIGINT" >&2; tail -5 "$WORK/track.log" >&2; exit 1; }
frames=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['frames'])" "$WORK/stats.json")
fps=$(python3 -c "import json,sys; print(round(json.load(open(sys.argv[1]))['fps'], 1))" "$WORK/stats.json")
rows=$(( $(wc -l < "$WORK/poses.csv") - 1 ))

python3 - "$OUT" "$WARMUP_S" "$FPS" "$frames" "$fps" "$rows" "${samples[@]}" <<'EOF'
import json, sys
out, warmup, fps, frames, tracked_fps, rows = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4]), float(sys.argv[5]), int(sys.argv[6])
samples = [json.loads(s) for s in sys.argv[7:]]
after = [s["rss_kb"] for s in samples if s["t_s"] >= warmup]
growth = (max(after) - after[0]) if after else None
result = {"benchmark": "live_soak", "fakes_fps": fps, "frames_tracked": frames, "tracker_fps": tracked_fps,
          "poses_rows": rows, "warmup_s": warmup, "rss_growth_after_warmup_kb": growth, "samples": samples}
json.dump(result, open(out, "w"), indent=1)
print(f"soak-live: {frames} frames at {tracked_fps} fps, {rows} poses on disk; RSS growth after {warmup} s: {growth} kB; {out}")
sys.exit(0 if growth is not None and growth < 1024 and rows == frames else 1)
EOF
