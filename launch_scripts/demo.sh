#!/usr/bin/env bash
# The main job on a fresh machine: set-up, build, then a fleet as separate processes over ROS 2 (DDS): the
# world node and one actor node per UAV, printing the per-episode metrics table.
# Arguments go to fleet.sh (`--uavs N --episodes E --seed S --policy P --out DIR`).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
./launch_scripts/setup.sh
cargo build --release --locked -q --bins
exec ./launch_scripts/fleet.sh --no-build --uavs 3 --episodes 3 "$@"
