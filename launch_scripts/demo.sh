#!/usr/bin/env bash
# The main job: sets up, builds and runs a fleet on the embedded default, then prints the metrics table.
# Arguments go to the fleet runner (`--uavs N --episodes E --seed S`).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
./launch_scripts/setup.sh
cargo build --release --locked -q -p aeris-sim
exec ./target/release/aeris-sim "$@"
