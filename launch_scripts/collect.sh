#!/usr/bin/env bash
# Builds the frozen flight log: the world node, one actor node per UAV running the TD3 behavior controller
# with Gaussian action noise, and the recorder, over DDS; then prints `trainer inspect` of the bag.
#
#   collect.sh --preset smoke|cpu|paper [--checkpoint FILE] [--sigma S] [--uavs M] [--seed S] [--out BAG_DIR] [--no-build]
#
# Presets (episodes x 200 slots): smoke 3 (600 transitions), cpu and paper 1000 (200,000: the paper's log).
# Log episodes use run seed --seed (default 101): disjoint from TD3 training (run seed 1) and from the
# evaluation episodes (trainer eval, run seed 0xE7A1); aeris_learn::seeds holds them all. The default
# checkpoint is the cpu TD3 run's best (on its validation episodes).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build_flag="" preset=smoke checkpoint="$root/results/local/td3_cpu/td3_best.safetensors" sigma=0.1 uavs=3 seed=101 out=""
while (($#)); do
    case "$1" in
        --preset) preset=$2; shift 2 ;;
        --checkpoint) checkpoint=$2; shift 2 ;;
        --sigma) sigma=$2; shift 2 ;;
        --uavs) uavs=$2; shift 2 ;;
        --seed) seed=$2; shift 2 ;;
        --out) out=$2; shift 2 ;;
        --no-build) build_flag=--no-build; shift ;;
        -h|--help) sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "collect.sh: unknown option $1" >&2; exit 2 ;;
    esac
done
case "$preset" in
    smoke) episodes=3 ;;
    cpu|paper) episodes=1000 ;;
    *) echo "collect.sh: unknown preset '$preset' (smoke, cpu, paper)" >&2; exit 2 ;;
esac
[ -e "$checkpoint" ] || { echo "collect.sh: no checkpoint $checkpoint (train one: trainer td3 --preset cpu --out results/local/td3_cpu)" >&2; exit 1; }
[ -n "$out" ] || out="$root/bags/local/log_${preset}_m${uavs}"
if [ -e "$out/metadata.yaml" ]; then
    echo "collect.sh: $out exists already (finished runs are not redone)" >&2
else
    rm -rf "$out"
    mkdir -p "$(dirname "$out")"
    "$root/launch_scripts/fleet.sh" --uavs "$uavs" --episodes "$episodes" --seed "$seed" --policy "$checkpoint" \
        --noise "$sigma" --noise-seed "$seed" --compress --record "$out" --out "$out.run" $build_flag
fi
"$root/target/release/trainer" inspect "$out"
