#!/usr/bin/env bash
# The gates CI runs before the tests: formatting, clippy on every target with warnings as errors, the API
# docs (rustdoc warnings as errors), and that each vendored crate (RustDDS, mcap) is the published crate
# plus its patch series. Needs the set-up (libtorch) that setup.sh installs.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
./launch_scripts/setup.sh
cargo fmt --all --check
cargo clippy --workspace --all-targets --release --locked -- -D warnings
nodes/third_party/check-patches.sh rustdds
nodes/third_party/check-patches.sh mcap
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --release --locked
