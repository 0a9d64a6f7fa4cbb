#!/usr/bin/env bash
# Runs every test of dom: formatting, lints, and the whole workspace's tests in release mode
# (one profile, so CI compiles everything once; the same target/release/dom serves the images
# and benchmarks). This is the test command named in README.md and run by .ci/run.
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== cargo fmt --check"
cargo fmt --all -- --check

echo "== cargo clippy (release, all targets, warnings are errors)"
cargo clippy --release --workspace --all-targets -- -D warnings

echo "== cargo test --release --workspace"
cargo test --release --workspace
