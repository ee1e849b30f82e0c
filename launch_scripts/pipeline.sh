#!/usr/bin/env bash
# The paper's experiments, from log to report, resumable (finished runs are not redone):
#   1 TD3 behavior controller   2 frozen log through the node graph (collect.sh)
#   3 offline training: 8 methods x seeds   4 evaluation: random mobility M=3 (+ support test), scale M=3..8
#   5 report: RESULTS/REPORT.md + RESULTS/plots/*.png
#
#   pipeline.sh --preset smoke|cpu|paper [--seeds "1 2 3"] [--results DIR] [--runs DIR] [--log BAG]
#               [--td3 DIR] [--jobs N] [--no-build] [--export-default]
#
# Defaults: RESULTS=results/<preset>, RUNS=results/local/<preset>/runs, LOG=bags/local/log_<preset>_m3,
# TD3=results/local/td3_<preset>. Presets: smoke (2 seeds, 5 + 2 evaluation episodes, minutes),
# cpu (3 seeds, 50 episodes at M=3, 10 per scale point; hours on 2 cores), paper (3 seeds, 50 + 50).
# --export-default copies STAR-CRDT seed 1's deployed (last) checkpoint to launch_scripts/models/ (demo.sh's fleet).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
preset="" seeds="" results="" runs="" log="" td3="" jobs=2 build=1 export_default=0
while (($#)); do
    case "$1" in
        --preset) preset=$2; shift 2 ;;
        --seeds) seeds=$2; shift 2 ;;
        --results) results=$2; shift 2 ;;
        --runs) runs=$2; shift 2 ;;
        --log) log=$2; shift 2 ;;
        --td3) td3=$2; shift 2 ;;
        --jobs) jobs=$2; shift 2 ;;
        --no-build) build=0; shift ;;
        --export-default) export_default=1; shift ;;
        -h|--help) sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "pipeline.sh: unknown option $1" >&2; exit 2 ;;
    esac
done
case "$preset" in
    smoke) : "${seeds:=1 2}"; episodes=5; scale_episodes=2 ;;
    cpu) : "${seeds:=1 2 3}"; episodes=50; scale_episodes=10 ;;
    paper) : "${seeds:=1 2 3}"; episodes=50; scale_episodes=50 ;;
    *) echo "pipeline.sh: --preset smoke|cpu|paper is required" >&2; exit 2 ;;
esac
: "${results:=$root/results/$preset}" "${runs:=$root/results/local/$preset/runs}"
: "${log:=$root/bags/local/log_${preset}_m3}" "${td3:=$root/results/local/td3_$preset}"
methods="star_crdt crdt dt bc td3_bc crr omiga omar"
# The pre-registered selection rule (README "Experiment protocol"): every method deploys its last
# checkpoint. The log-only IQL score picks best.safetensors, kept only as a diagnostic.
checkpoint=last
scale_uavs="3 4 5 6 8"
# Zero-shot road-map deployment (SPEC §5): the shipped OSM scenes at M = 3 and 6.
road_scenes="helsinki_grid kotka_corridor kotka_sparse"
road_uavs="3 6"
scenes_dir="$root/launch_scripts/scenes"
bin="$root/target/release"
mkdir -p "$results" "$runs"
times="$results/stage_times.tsv" commands="$results/commands.txt"
echo "launch_scripts/pipeline.sh --preset $preset --seeds \"$seeds\"   # $(date -u +%Y-%m-%dT%H:%MZ)" >> "$commands"

say() { echo "[pipeline $preset] $*" >&2; }
# stage NAME DONE_TEST COMMAND...: runs COMMAND unless DONE_TEST (a file) exists; logs its time.
stage() {
    local name=$1 done_file=$2; shift 2
    if [ -e "$done_file" ]; then
        say "$name: already done"
        printf '%s\t0\talready done\n' "$name" >> "$times"
        return
    fi
    say "$name ..."
    local start=$SECONDS
    "$@"
    printf '%s\t%s\tran\n' "$name" "$((SECONDS - start))" >> "$times"
}

if ((build)); then
    "$root/launch_scripts/setup.sh"
    (cd "$root" && cargo build --release --bins --quiet)
fi

# 1 TD3 behavior controller.
stage "1 TD3 behavior controller" "$td3/td3_best.safetensors" \
    "$bin/trainer" td3 --preset "$preset" --seed 1 --out "$td3"
grep -q "trainer td3" "$commands" || echo "trainer td3 --preset $preset --seed 1 --out $td3" >> "$commands"

# 2 The frozen log, recorded from the node graph.
stage "2 frozen log (collect.sh)" "$log/metadata.yaml" \
    "$root/launch_scripts/collect.sh" --preset "$preset" --checkpoint "$td3/td3_best.safetensors" --out "$log" --no-build
grep -q "collect.sh" "$commands" || echo "launch_scripts/collect.sh --preset $preset --checkpoint $td3/td3_best.safetensors --out $log" >> "$commands"

# 2b The σ = 0.3 sensitivity log (same TD3 checkpoint and episodes, more exploration noise): recorded and
# inspected so the report can say how the log's quality moves with σ; not trained on by the protocol.
if [ "$preset" != smoke ]; then
    stage "2b sensitivity log sigma 0.3" "${log}_sigma0.3/metadata.yaml" \
        "$root/launch_scripts/collect.sh" --preset "$preset" --checkpoint "$td3/td3_best.safetensors" --sigma 0.3 --out "${log}_sigma0.3" --no-build
fi

# 3 Offline training, seed by seed so every method has seed 1 first.
train_all() {
    local n=0 total=$(( $(wc -w <<< "$methods") * $(wc -w <<< "$seeds") ))
    for seed in $seeds; do
        for algo in $methods; do
            n=$((n + 1))
            say "3 training $algo seed $seed ($n/$total)"
            "$bin/trainer" train --algo "$algo" --bag "$log" --preset "$preset" --seed "$seed" --out "$runs/$algo/seed$seed" --no-ros
        done
    done
}
all_trained() {
    for seed in $seeds; do for algo in $methods; do
        grep -q '"done": true' "$runs/$algo/seed$seed/state/run.json" 2>/dev/null || return 1
    done; done
}
if all_trained; then stage "3 offline training" "$runs"; else stage "3 offline training" /nonexistent/ train_all; fi
grep -q "trainer train" "$commands" || echo "trainer train --algo ALGO --bag $log --preset $preset --seed SEED --out $runs/ALGO/seedSEED   # ALGO in $methods, SEED in $seeds" >> "$commands"

# 3b Critic probe of every trained run (log data only): can its critics rank beam corrections?
probe_runs=()
for seed in $seeds; do for algo in $methods; do probe_runs+=(--run "$runs/$algo/seed$seed"); done; done
stage "3b critic probe" "$results/critic_probe.md" bash -c '"$0" critic-probe --bag "$1" --out "$2.json" "${@:4}" > "$2.md.tmp" && mv "$2.md.tmp" "$2.md"' \
    "$bin/trainer" "$log" "$results/critic_probe" _ "${probe_runs[@]}"
grep -q "trainer critic-probe" "$commands" || echo "trainer critic-probe --bag $log --run RUN ... --out $results/critic_probe.json   # every trained run" >> "$commands"

# 4 Evaluation jobs (one libtorch thread each, --jobs in parallel); a finished file is not redone.
# protocol DIR SUPPORT ARGS...: every method × seed, TD3 and the heuristic, evaluated into DIR with ARGS;
# SUPPORT (the support-test flags, or "") goes to all but the heuristic.
protocol() {
    local dir=$1 support=$2; shift 2
    for seed in $seeds; do for algo in $methods; do
        echo "$dir/${algo}_seed$seed.json --policy $runs/$algo/seed$seed/$checkpoint.safetensors $* $support"
    done; done
    echo "$dir/td3.json --policy $td3/td3_best.safetensors $* $support"
    echo "$dir/heuristic.json --policy heuristic $*"
}
eval_jobs() {
    protocol "$results/eval/random_m3" "--support-bag $log" --episodes "$episodes"
    for m in $scale_uavs; do
        protocol "$results/eval/scale_m$m" "" --episodes "$scale_episodes" --uavs "$m"
    done
    for scene in $road_scenes; do for m in $road_uavs; do
        protocol "$results/eval/road_${scene}_m$m" "" --roads "$scenes_dir/$scene.yaml" --uavs "$m" --episodes "$scale_episodes"
    done; done
}
evaluate_all() {
    local todo
    todo=$(eval_jobs | while read -r out rest; do [ -e "$out" ] || echo "$out $rest"; done)
    local total; total=$(grep -c . <<< "$todo" || true)
    say "4 evaluation: $total evaluations to run, $jobs at a time"
    # shellcheck disable=SC2016
    grep . <<< "$todo" | nl -w1 -s' ' | xargs -P "$jobs" -L 1 bash -c '
        n=$0 out=$1; shift
        mkdir -p "$(dirname "$out")"
        "'"$bin"'/trainer" evaluate "$@" --out "$out" > "${out%.json}.log" 2>&1 || { echo "evaluation failed: $out (see ${out%.json}.log)" >&2; exit 255; }
        echo "[pipeline] 4 evaluation $n/'"$total"' done: ${out#'"$results"'/}" >&2'
}
if [ -z "$(eval_jobs | while read -r out rest; do [ -e "$out" ] || echo x; done)" ]; then
    stage "4 evaluation" "$results/eval"
else
    stage "4 evaluation" /nonexistent/ evaluate_all
fi
grep -q "trainer evaluate" "$commands" || echo "trainer evaluate --policy RUN/$checkpoint.safetensors --episodes $episodes --support-bag $log --out $results/eval/random_m3/ALGO_seedSEED.json   # scale: --uavs M --episodes $scale_episodes; roads: --roads launch_scripts/scenes/SCENE.yaml --uavs M --episodes $scale_episodes" >> "$commands"

# 5 Report, with one representative STAR-CRDT rollout on the dense road scene (the paper's Fig. 8).
start=$SECONDS
first_seed=${seeds%% *}
trajectory="$results/plots/road_trajectory.png"
[ -e "$trajectory" ] || "$bin/trainer" trajectory --policy "$runs/star_crdt/seed$first_seed/$checkpoint.safetensors" \
    --roads "$scenes_dir/helsinki_grid.yaml" --out "$trajectory" >&2
"$bin/trainer" report --results "$results" --runs "$runs" --preset "$preset" --td3 "$td3" --log "$log"
printf '5 report\t%s\tran\n' "$((SECONDS - start))" >> "$times"
grep -q "trainer trajectory" "$commands" || echo "trainer trajectory --policy $runs/star_crdt/seed$first_seed/$checkpoint.safetensors --roads $scenes_dir/helsinki_grid.yaml --out $trajectory" >> "$commands"
grep -q "trainer report" "$commands" || echo "trainer report --results $results --runs $runs --preset $preset --td3 $td3 --log $log" >> "$commands"

if ((export_default)); then
    models="$root/launch_scripts/models"
    mkdir -p "$models"
    cp "$runs/star_crdt/seed1/$checkpoint.safetensors" "$models/star_crdt_m3_$preset.safetensors"
    cp "$runs/star_crdt/seed1/$checkpoint.json" "$models/star_crdt_m3_$preset.json"
    say "exported $models/star_crdt_m3_$preset.safetensors"
fi
say "done: $results/REPORT.md"
