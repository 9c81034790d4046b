#!/usr/bin/env bash
# The README's test command: every test of both feature sets, in release mode.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --release --all-targets
