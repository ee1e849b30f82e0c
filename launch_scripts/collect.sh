#!/usr/bin/env bash
# Builds the frozen flight log: the world node, one actor node per UAV running the TD3 behavior controller
# with Gaussian action noise, and the recorder, over DDS; then prints `trainer inspect` of the bag.
#
#   collect.sh --preset smoke|cpu|paper [--checkpoint FILE] [--sigma S] [--uavs M] [--seed S] [--out BAG_DIR] [--no-build]
#
# Episodes per preset, the default run seed and fleet size come from `trainer plan --preset P` (the
# experiment plan in aeris_learn::plan, the seeds in aeris_learn::seeds): the log's run seed is disjoint
# from TD3's training and validation episodes and from the evaluation episodes. The default checkpoint is
# the cpu TD3 run's best (on its validation episodes).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=1 preset=smoke checkpoint="$root/results/local/td3_cpu/td3_best.safetensors" sigma=0.1 uavs="" seed="" out=""
while (($#)); do
    case "$1" in
        --preset) preset=$2; shift 2 ;;
        --checkpoint) checkpoint=$2; shift 2 ;;
        --sigma) sigma=$2; shift 2 ;;
        --uavs) uavs=$2; shift 2 ;;
        --seed) seed=$2; shift 2 ;;
        --out) out=$2; shift 2 ;;
        --no-build) build=0; shift ;;
        -h|--help) sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "collect.sh: unknown option $1" >&2; exit 2 ;;
    esac
done
case "$preset" in
    smoke|cpu|paper) ;;
    *) echo "collect.sh: unknown preset '$preset' (smoke, cpu, paper)" >&2; exit 2 ;;
esac
if ((build)); then "$root/launch_scripts/build.sh"; fi
# The preset's log episodes, the log's run seed and fleet size: the trainer's experiment plan (read in a
# subshell, so its other names, `checkpoint` among them, do not replace this script's).
plan=$("$root/target/release/trainer" plan --preset "$preset")
read -r episodes log_run_seed log_uavs < <(eval "$plan"; echo "$log_episodes $log_run_seed $log_uavs")
: "${seed:=$log_run_seed}" "${uavs:=$log_uavs}"
[ -e "$checkpoint" ] || { echo "collect.sh: no checkpoint $checkpoint (train one: trainer td3 --preset cpu --out results/local/td3_cpu)" >&2; exit 1; }
[ -n "$out" ] || out="$root/bags/local/log_${preset}_m${uavs}"
if [ -e "$out/metadata.yaml" ]; then
    echo "collect.sh: $out exists already (finished runs are not redone)" >&2
else
    rm -rf "$out"
    mkdir -p "$(dirname "$out")"
    "$root/launch_scripts/fleet.sh" --uavs "$uavs" --episodes "$episodes" --seed "$seed" --policy "$checkpoint" \
        --noise "$sigma" --noise-seed "$seed" --compress --record "$out" --out "$out.run" --no-build
fi
"$root/target/release/trainer" inspect "$out"
