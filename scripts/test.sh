#!/usr/bin/env bash
# Runs every test of dom: formatting, lints, the whole workspace's tests in release mode
# (one profile, so CI compiles everything once), then the cross-container test of the
# distributed deployment (deploy/test.sh) on an image made from the same target/release/dom.
# This is the test command named in README.md and run by .ci/run.
#
# Env: DOM_SKIP_DEPLOY_TEST=1 skips the deployment test (for a machine without Docker; CI
# never sets it); DOM_TEST_REQUIRE_SUCCESS=1 makes it also require the realtime run, after
# regulation's two restarts, to succeed (the lockstep run must always succeed).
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

# The algorithm crates build without the network: their Zenoh wrappers sit behind the
# `service` feature, which only the binaries and the integration tests enable.
ALGORITHMS="dom-planner dom-target dom-transfer dom-sim dom-regulation dom-perception dom-actuation"
echo "== the algorithm crates without zenoh, tokio or clap"
for crate in $ALGORITHMS; do
    if cargo tree -p "$crate" -e normal --prefix none | grep -E '^(zenoh|tokio|clap) '; then
        echo "$crate depends on the network stack (above)"
        exit 1
    fi
done
# shellcheck disable=SC2086
cargo check --release $(printf -- '-p %s ' $ALGORITHMS)

echo "== cargo test --release --workspace"
cargo test --release --workspace

if [ "${DOM_SKIP_DEPLOY_TEST:-0}" = "1" ]; then
    echo "== deploy/test.sh skipped (DOM_SKIP_DEPLOY_TEST=1)"
    exit 0
fi
# The integration tests of dom-cli run the `dom` binary, so `cargo test` above has just built
# target/release/dom with the release profile; build it only if it is missing (a no-op
# otherwise: no second compile).
if [ ! -x target/release/dom ]; then
    echo "== cargo build --release -p dom-cli (target/release/dom is missing)"
    cargo build --release -p dom-cli
fi
echo "== deploy/test.sh (the stack in containers: docker import of target/release/dom, docker-compose)"
deploy/test.sh
