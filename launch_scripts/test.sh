#!/usr/bin/env bash
# Runs every test of the workspace (unit, property, integration and SITL tests) after making sure the
# set-up is in place. Extra arguments go to `cargo test` (e.g. `-p isac`).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
./launch_scripts/setup.sh
# Release mode: the SITL and training tests run real fleets and real libtorch steps.
cargo test --workspace --release --locked "$@"
