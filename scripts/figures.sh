#!/usr/bin/env bash
# Regenerates every figure in docs/ from the current code with the release binary:
#   docs/plan-narrow-passage.svg     dom plan sim/scenarios/narrow-passage.toml
#   docs/report-single-point.svg     dom run  sim/scenarios/single-point.toml (lockstep)
#   docs/squeeze-frames.svg          dom sim  sim/scenarios/squeeze-sheet.toml --script sim/moves/squeeze-sheet.toml
#   docs/dashboard-narrow-passage.png  headless Chromium on `dom run sim/scenarios/narrow-passage.toml --dashboard`,
#                                    taken after the (lockstep) run has ended
# Every run is lockstep with the scenario's own seed, so the figures are the same on every
# machine for the same code. The run outputs (plan.json, report.json, ...) stay in $OUT.
#
# Env: DOM=path/to/dom uses that binary instead of target/release/dom (which is built with
# `cargo build --release -p dom-cli` when missing); OUT=dir for the run outputs (default
# target/tmp/figures); DOM_SKIP_SCREENSHOT=1 leaves the dashboard screenshot as it is;
# DASHBOARD_ADDR=host:port for the dashboard (default 127.0.0.1:8097).
set -euo pipefail
cd "$(dirname "$0")/.."

DOM="${DOM:-target/release/dom}"
OUT="${OUT:-target/tmp/figures}"
ADDR="${DASHBOARD_ADDR:-127.0.0.1:8097}"
if [ ! -x "$DOM" ]; then
    echo "== cargo build --release -p dom-cli ($DOM is missing)"
    cargo build --release -p dom-cli
    DOM=target/release/dom
fi
mkdir -p "$OUT"

echo "== plan: narrow-passage"
"$DOM" plan sim/scenarios/narrow-passage.toml --out "$OUT/plan-narrow-passage"
cp "$OUT/plan-narrow-passage/plan.svg" docs/plan-narrow-passage.svg

echo "== run: single-point"
# dom run exits 1 when the task does not succeed; the figure is still written
"$DOM" run sim/scenarios/single-point.toml --quiet --no-record --out "$OUT/run-single-point" \
    || echo "dom run single-point exited $? (see $OUT/run-single-point/report.json)"
cp "$OUT/run-single-point/report.svg" docs/report-single-point.svg

echo "== sim: squeeze-sheet"
"$DOM" sim sim/scenarios/squeeze-sheet.toml --script sim/moves/squeeze-sheet.toml \
    --out "$OUT/sim-squeeze-sheet"
cp "$OUT/sim-squeeze-sheet/frames.svg" docs/squeeze-frames.svg

if [ "${DOM_SKIP_SCREENSHOT:-0}" = "1" ]; then
    echo "== dashboard screenshot skipped (DOM_SKIP_SCREENSHOT=1)"
    exit 0
fi
CHROMIUM=""
for c in chromium chromium-browser; do
    if command -v "$c" >/dev/null 2>&1; then CHROMIUM="$c"; break; fi
done
if [ -z "$CHROMIUM" ]; then
    echo "headless Chromium is missing (apt-get install -y chromium); the screenshot is not made" >&2
    exit 1
fi

echo "== dashboard: narrow-passage (lockstep run, screenshot after its end)"
run_dir="$OUT/run-narrow-passage-dashboard"
rm -rf "$run_dir"
"$DOM" run sim/scenarios/narrow-passage.toml --quiet --no-record --out "$run_dir" \
    --dashboard "$ADDR" >"$OUT/dashboard-run.log" 2>&1 &
dom_pid=$!
trap 'kill "$dom_pid" 2>/dev/null || true' EXIT
# the run is over when dom says so; the dashboard stays up until it is killed (report.json
# is written only then)
ended="the run has ended"
for _ in $(seq 1 600); do
    grep -q "$ended" "$OUT/dashboard-run.log" && break
    if ! kill -0 "$dom_pid" 2>/dev/null; then
        echo "dom run --dashboard ended early:" >&2
        cat "$OUT/dashboard-run.log" >&2
        exit 1
    fi
    sleep 0.5
done
if ! grep -q "$ended" "$OUT/dashboard-run.log"; then
    echo "the narrow-passage run did not end in 300 s" >&2
    exit 1
fi
sleep 1
# the page holds an open Server-Sent Events stream, so it never finishes loading: --timeout
# takes the screenshot 5 s after the start instead; `timeout` bounds a Chromium that hangs
timeout 120 "$CHROMIUM" --headless --no-sandbox --disable-gpu --hide-scrollbars \
    --window-size=1300,720 --timeout=5000 \
    --screenshot="$OUT/dashboard-narrow-passage.png" "http://$ADDR/" \
    >"$OUT/chromium.log" 2>&1
# a page that had not drawn yet is one flat colour and compresses to a few KB
if [ "$(stat -c %s "$OUT/dashboard-narrow-passage.png")" -lt 20000 ]; then
    echo "the dashboard screenshot looks empty ($OUT/dashboard-narrow-passage.png)" >&2
    exit 1
fi
cp "$OUT/dashboard-narrow-passage.png" docs/dashboard-narrow-passage.png
kill -INT "$dom_pid" 2>/dev/null || true
wait "$dom_pid" 2>/dev/null || true
trap - EXIT
grep -v "WARN" "$OUT/dashboard-run.log" | grep "narrow-passage \[" || true
echo "== figures written into docs/ (run outputs in $OUT)"
