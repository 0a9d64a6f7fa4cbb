#!/usr/bin/env bash
# Runs every test of dom: formatting, lints, and the whole workspace's tests in release mode
# (one profile, so CI compiles everything once; the same target/release/dom serves the images
# and benchmarks). This is the test command named in README.md and run by .ci/run.
set -euo pipefail
cd "$(dirname "$0")/.."

# the dashboard test drives Debian's headless Chromium; install it when it is missing
if ! command -v chromium >/dev/null 2>&1; then
    echo "== installing chromium (for the dashboard test)"
    SUDO=""
    if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
    $SUDO apt-get update -qq
    $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium
fi

echo "== cargo fmt --check"
cargo fmt --all -- --check

echo "== cargo clippy (release, all targets, warnings are errors)"
cargo clippy --release --workspace --all-targets -- -D warnings

echo "== cargo test --release --workspace"
cargo test --release --workspace
