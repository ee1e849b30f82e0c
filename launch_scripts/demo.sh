#!/usr/bin/env bash
# The main job on a fresh machine: set-up, build, then a fleet as separate processes over ROS 2 (DDS): the
# world node and one actor node per UAV running the embedded STAR-CRDT checkpoint (launch_scripts/models/,
# provenance beside it), printing the per-episode metrics table.
# Arguments go to fleet.sh (`--uavs N --episodes E --seed S --policy P --out DIR`; a later --policy wins).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
./launch_scripts/setup.sh
./launch_scripts/build.sh
model="$root/launch_scripts/models/star_crdt_m3_cpu.safetensors"
policy=(--policy heuristic)
if [ -e "$model" ]; then
    policy=(--policy "$model")
else
    echo "demo.sh: no embedded checkpoint at $model; flying the heuristic controller" >&2
fi
exec ./launch_scripts/fleet.sh --no-build --uavs 3 --episodes 3 "${policy[@]}" "$@"
