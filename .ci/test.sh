#!/usr/bin/env bash
# The README's test command: every test, in release mode, for both feature sets:
# the default build (Embree + the pure-Rust BVH) and the build without Embree.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --release --all-targets
cargo test --release --all-targets --no-default-features
