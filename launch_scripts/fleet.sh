#!/usr/bin/env bash
# Starts a fleet as separate processes over ROS 2 (DDS): one world node and one actor node per UAV (once
# the world has admitted the fleet: it refuses one larger than this machine holds, naming the limit), waits
# for the world to finish its episodes, prints the per-episode metrics table and stops every child
# it started (also on Ctrl-C, TERM or when a node dies; a recording's bag is finished first). Exits
# 2 when the world refuses the fleet (--no-admission skips that check), non-zero if a node failed, 130 on
# Ctrl-C, 143 on TERM.
#
#   fleet.sh --uavs 3 --episodes 3 --seed 1 [--policy heuristic] [--out DIR] [--domain ID]
#            [--config world.yaml] [--params-file fleet.yaml] [--horizon T] [--timeout-ms MS]
#            [--real-time-factor F] [--overlay-dir DIR] [--record BAG_DIR [--compress]]
#            [--noise SIGMA [--noise-seed N]] [--namespace /NS] [--foxglove [PORT]] [--no-admission]
#            [--no-build]
#
# DIR gets metrics.jsonl (one line per episode: the five paper metrics and fallback counts) and one log
# per node. With --params-file every node reads the same ROS 2 params YAML (a `/**` base plus one section
# per node, e.g. `/uav1/actor`). With --overlay-dir, node X also reads DIR/X.yaml (world.yaml, uav0.yaml, ...)
# after the shared file: one base plus one file per UAV, as on real UAV computers. With --record the
# recorder node writes every fleet topic into the rosbag2 bag BAG_DIR, complete before the script exits.
# With --namespace /NS the whole fleet lives under /NS (the world and recorder in /NS, actors in /NS/uavN,
# topics /NS/uav0/observation, /NS/world/state, ...), so fleets in different namespaces share a domain.
# With --foxglove the Foxglove bridge serves the fleet's topics on ws://0.0.0.0:PORT (default 8765) for
# the Foxglove app (open launch_scripts/foxglove_layout.json there); it stops with the fleet.
set -uo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)

uavs=3 episodes=3 seed=1 policy=heuristic out="" domain="${ROS_DOMAIN_ID:-0}" config="" params_file=""
horizon="" timeout_ms="" rtf="" build=1 admission=true overlay_dir="" record="" compress="" noise="" noise_seed=0 ns="" foxglove=""
usage() { sed -n '2,23p' "$0" | sed 's/^# \{0,1\}//'; exit "${1:-0}"; }
while (($#)); do
    case "$1" in
        --uavs) uavs=$2; shift 2 ;;
        --episodes) episodes=$2; shift 2 ;;
        --seed) seed=$2; shift 2 ;;
        --policy) policy=$2; shift 2 ;;
        --checkpoint) policy=$2; shift 2 ;;
        --out) out=$2; shift 2 ;;
        --domain) domain=$2; shift 2 ;;
        --config) config=$2; shift 2 ;;
        --params-file) params_file=$2; shift 2 ;;
        --horizon) horizon=$2; shift 2 ;;
        --timeout-ms) timeout_ms=$2; shift 2 ;;
        --real-time-factor) rtf=$2; shift 2 ;;
        --overlay-dir) overlay_dir=$2; shift 2 ;;
        --record) record=$2; shift 2 ;;
        --compress) compress=--compress; shift ;;
        --noise) noise=$2; shift 2 ;;
        --noise-seed) noise_seed=$2; shift 2 ;;
        --namespace) ns=${2%/}; shift 2 ;;
        --foxglove)
            if [[ "${2:-}" =~ ^[0-9]+$ ]]; then foxglove=$2; shift 2; else foxglove=8765; shift; fi ;;
        --no-build) build=0; shift ;;
        --no-admission) admission=false; shift ;;
        -h|--help) usage 0 ;;
        *) echo "fleet.sh: unknown option $1" >&2; usage 2 ;;
    esac
done
[[ "$uavs" =~ ^[1-9][0-9]*$ ]] || { echo "fleet.sh: --uavs must be a positive integer, got '$uavs'" >&2; exit 2; }
[[ -z "$ns" || "$ns" =~ ^(/[A-Za-z_][A-Za-z0-9_]*)+$ ]] ||
    { echo "fleet.sh: --namespace must be an absolute ROS namespace like /fleet_a, got '$ns'" >&2; exit 2; }

if ((build)); then
    packages=(-p aeris-world -p aeris-actor -p aeris-recorder)
    [ -n "$foxglove" ] && packages+=(-p aeris-bridge)
    "$root/launch_scripts/build.sh" "${packages[@]}" || exit 1
fi
bin="$root/target/release"
[ -n "$out" ] || out=$(mktemp -d "${TMPDIR:-/tmp}/aeris-fleet.XXXXXX")
mkdir -p "$out"
export ROS_DOMAIN_ID=$domain

common=()
[ -n "$config" ] && common+=(--config "$config")
ros_common=()
[ -n "$params_file" ] && ros_common+=(--params-file "$params_file")

# The ROS params files of node $1: the shared one, then its own overlay if there is one.
params_of() {
    local files=("${ros_common[@]}")
    [ -n "$overlay_dir" ] && [ -f "$overlay_dir/$1.yaml" ] && files+=(--params-file "$overlay_dir/$1.yaml")
    local f
    for f in "${files[@]}"; do printf '%s\n' "$f"; done
}

# Admission first, before any node exists: the world says whether this machine holds the fleet (its own
# memory, the actors' memory and cores), or names the limit and the largest fleet that fits.
mapfile -t world_params < <(params_of world)
"$bin/world" "${common[@]}" --uavs "$uavs" --check-admission --ros-args "${world_params[@]}" -p "admission:=$admission" ||
    exit 2

pids=()
names=()
logs=()
recorder_pid=""
# SIGINT makes the recorder take what is still queued and finish its bag (summary, metadata.yaml). With
# an argument N, one that has not finished in N seconds is killed. Its exit status is the function's.
finish_recorder() {
    kill -INT "$recorder_pid" 2>/dev/null
    if (($#)); then
        for _ in $(seq $(($1 * 10))); do kill -0 "$recorder_pid" 2>/dev/null || break; sleep 0.1; done
        if kill -0 "$recorder_pid" 2>/dev/null; then
            echo "fleet: the recorder did not finish its bag in $1 s; killed" >&2
            kill -KILL "$recorder_pid" 2>/dev/null
        fi
    fi
    wait "$recorder_pid"
}
# The actors and the world stop first, so the recorder's bag ends with everything they sent.
cleanup() {
    for pid in "${pids[@]}"; do kill -INT "$pid" 2>/dev/null; done
    sleep 0.3
    for pid in "${pids[@]}"; do kill -KILL "$pid" 2>/dev/null; done
    if [ -n "$recorder_pid" ]; then
        finish_recorder 30
        recorder_pid=""
    fi
    wait 2>/dev/null
}
trap 'cleanup; exit 130' INT
trap 'cleanup; exit 143' TERM
trap cleanup EXIT

if [ -n "$foxglove" ]; then
    "$bin/aeris-bridge" --port "$foxglove" --uavs "$uavs" --ros-args -r "__ns:=${ns:-/}" >"$out/bridge.log" 2>&1 &
    bridge_pid=$!
    pids+=("$bridge_pid")
    names+=("bridge")
    logs+=("$out/bridge.log")
    for _ in $(seq 100); do grep -q "serving ws://" "$out/bridge.log" 2>/dev/null && break; sleep 0.1; done
    if ! kill -0 "$bridge_pid" 2>/dev/null; then
        echo "fleet: the Foxglove bridge did not start:" >&2
        tail -n 3 "$out/bridge.log" >&2
        exit 1
    fi
    echo "fleet: Foxglove: connect the app to ws://$(hostname -f 2>/dev/null || hostname):$foxglove" >&2
fi
if [ -n "$record" ]; then
    "$bin/recorder" --out "$record" --uavs "$uavs" $compress --ros-args -r "__ns:=${ns:-/}" \
        >"$out/recorder.log" 2>&1 &
    recorder_pid=$!
fi
actor_params=()
[ -n "$record" ] && actor_params=(-p wait_for_recorder:=true)
[ -n "$noise" ] && actor_params+=(-p "action_noise_std:=$noise" -p "noise_seed:=$noise_seed")
for ((u = 0; u < uavs; u++)); do
    mapfile -t own_params < <(params_of "uav$u")
    "$bin/actor" "${common[@]}" --policy "$policy" --ros-args -r "__ns:=$ns/uav$u" "${own_params[@]}" \
        "${actor_params[@]}" >"$out/actor$u.log" 2>&1 &
    pids+=($!)
    names+=("actor $ns/uav$u")
    logs+=("$out/actor$u.log")
done
world_args=(--uavs "$uavs" --episodes "$episodes" --seed "$seed" --metrics "$out/metrics.jsonl")
[ -n "$horizon" ] && world_args+=(--horizon "$horizon")
[ -n "$timeout_ms" ] && world_args+=(--timeout-ms "$timeout_ms")
[ -n "$rtf" ] && world_args+=(--real-time-factor "$rtf")
recorder_params=()
[ -n "$record" ] && recorder_params=(-p wait_for_recorder:=true)
"$bin/world" "${common[@]}" "${world_args[@]}" --ros-args -r "__ns:=${ns:-/}" "${world_params[@]}" "${recorder_params[@]}" \
    -p "admission:=$admission" \
    >"$out/world.out" 2>"$out/world.log" &
world_pid=$!
pids+=("$world_pid")
names+=("world")
logs+=("$out/world.log")

echo "fleet: $uavs UAVs, $episodes episodes, seed $seed, policy $policy, domain $ROS_DOMAIN_ID${ns:+, namespace $ns}, \
logs in $out" >&2
status=0
while kill -0 "$world_pid" 2>/dev/null; do
    for i in "${!pids[@]}"; do
        pid=${pids[$i]}
        [ "$pid" = "$world_pid" ] && continue
        if ! kill -0 "$pid" 2>/dev/null; then
            wait "$pid"; rc=$?
            echo "fleet: ${names[$i]} exited early (status $rc); see ${logs[$i]}" >&2
            tail -n 5 "${logs[$i]}" >&2
            status=1
            break 2
        fi
    done
    sleep 0.2
done
if ((status == 0)); then
    wait "$world_pid"; rc=$?
    if ((rc != 0)); then
        echo "fleet: world failed (status $rc):" >&2
        tail -n 20 "$out/world.log" >&2
        status=1
    fi
fi
if [ -n "$recorder_pid" ]; then
    finish_recorder; rc=$?
    recorder_pid=""
    if ((rc == 0)); then
        echo "bag: $record" >&2
    else
        echo "fleet: recorder failed; see $out/recorder.log" >&2
        tail -n 5 "$out/recorder.log" >&2
        status=1
    fi
fi
cat "$out/world.out"
echo "metrics: $out/metrics.jsonl" >&2
exit "$status"
