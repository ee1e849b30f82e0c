#!/usr/bin/env bash
# The gates CI runs before the tests: formatting, clippy on every target with warnings as errors, and the
# API docs (rustdoc warnings as errors), and that the vendored RustDDS is the published crate plus its patch
# series. Needs the set-up (libtorch) that setup.sh installs.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
./launch_scripts/setup.sh
cargo fmt --all --check
cargo clippy --workspace --all-targets --release --locked -- -D warnings
nodes/third_party/rustdds/patches/check.sh
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --release --locked
