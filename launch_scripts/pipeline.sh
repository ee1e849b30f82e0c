#!/usr/bin/env bash
# The paper's experiments, from log to report, resumable (finished runs are not redone):
#   1 TD3 behavior controller   2 frozen log through the node graph (collect.sh), its beam labels and headroom
#   3 offline training: 10 methods x seeds   4 evaluation: random mobility M=3 (+ support test and the beam
#   references), scale M=3..8, roads; the share of the log's beam headroom every run captures
#   5 critic probe, road rollout   6 report: RESULTS/REPORT.md + RESULTS/plots/*.png
#
#   pipeline.sh --preset smoke|cpu|paper [--seeds "1 2 3"] [--results DIR] [--runs DIR] [--log BAG]
#               [--td3 DIR] [--parallel N] [--jobs DIR | --slurm DIR] [--no-build] [--export-default]
#
# Every stage is a file of self-contained, idempotent job lines (RESULTS/jobs/N-stage.jobs) run by GNU
# parallel, --parallel N at a time (default 2; one libtorch thread per job). --jobs DIR writes the remaining
# jobs' files and DIR/run.sh (stage by stage through `parallel`, which takes --sshlogin for more hosts over
# a shared folder) instead of running them; --slurm DIR writes them with one sbatch job array per stage and
# DIR/submit.sh, each stage --dependency=afterok on the one before.
#
# Defaults: RESULTS=results/<preset>, RUNS=results/local/<preset>/runs, LOG=bags/local/log_<preset>_m3,
# TD3=results/local/td3_<preset>. Presets: smoke (2 seeds, 5 + 2 evaluation episodes, minutes),
# cpu (5 seeds, 50 episodes at M=3, 10 per scale point; hours on 2 cores), paper (5 seeds, 50 + 50).
# --export-default copies STAR-CRDT seed 1's deployed (last) checkpoint to launch_scripts/models/ (demo.sh's fleet).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
preset="" seeds="" results="" runs="" log="" td3="" parallel=2 build=1 export_default=0 write_jobs="" slurm=0
while (($#)); do
    case "$1" in
        --preset) preset=$2; shift 2 ;;
        --seeds) seeds=$2; shift 2 ;;
        --results) results=$2; shift 2 ;;
        --runs) runs=$2; shift 2 ;;
        --log) log=$2; shift 2 ;;
        --td3) td3=$2; shift 2 ;;
        --parallel) parallel=$2; shift 2 ;;
        --jobs) write_jobs=$2; shift 2 ;;
        --slurm) write_jobs=$2; slurm=1; shift 2 ;;
        --no-build) build=0; shift ;;
        --export-default) export_default=1; shift ;;
        -h|--help) sed -n '2,21p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "pipeline.sh: unknown option $1" >&2; exit 2 ;;
    esac
done
case "$preset" in
    smoke|cpu|paper) ;;
    *) echo "pipeline.sh: --preset smoke|cpu|paper is required" >&2; exit 2 ;;
esac
: "${results:=$root/results/$preset}" "${runs:=$root/results/local/$preset/runs}"
: "${td3:=$root/results/local/td3_$preset}"
scenes_dir="$root/launch_scripts/scenes"
bin="$root/target/release"
if ((build)) && [ -z "$write_jobs" ]; then
    "$root/launch_scripts/setup.sh"
    (cd "$root" && cargo build --release --bins --quiet)
fi
[ -x "$bin/trainer" ] || { echo "pipeline.sh: no $bin/trainer (build it: launch_scripts/build.sh)" >&2; exit 1; }
# The methods, seeds, episode counts, protocols and the deployed checkpoint (the pre-registered selection
# rule: every method deploys its last one) come from the trainer, the same values the report reads.
user_seeds=$seeds
eval "$("$bin/trainer" plan --preset "$preset")"
seeds=${user_seeds:-$seeds}
first_seed=${seeds%% *}
: "${log:=$root/bags/local/log_${preset}_m$log_uavs}"
mkdir -p "$results" "$runs"
times="$results/stage_times.tsv" commands="$results/commands.txt"
jobs_dir=${write_jobs:-$results/jobs}
mkdir -p "$jobs_dir"
rm -f "$jobs_dir"/*.jobs
[ -n "$write_jobs" ] || echo "launch_scripts/pipeline.sh --preset $preset --seeds \"$seeds\"   # $(date -u +%Y-%m-%dT%H:%MZ)" >> "$commands"

say() { echo "[pipeline $preset] $*" >&2; }
q() { printf '%q' "$1"; }
# job STAGE_FILE DONE_FILE COMMAND: appends COMMAND as one job line unless DONE_FILE exists; the line
# itself re-checks DONE_FILE, so rerunning a job file redoes nothing.
job() {
    local file=$1 done_file=$2; shift 2
    [ -e "$done_file" ] && return 0
    echo "[ -e $(q "$done_file") ] || { $*; }" >> "$jobs_dir/$file"
}
# run_stage NAME FILE: runs a stage's job file through GNU parallel and logs its wall time.
run_stage() {
    local name=$1 file=$jobs_dir/$2
    if [ ! -s "$file" ]; then
        say "$name: already done"
        printf '%s\t0\talready done\n' "$name" >> "$times"
        return
    fi
    say "$name: $(grep -c . "$file") jobs, $parallel at a time"
    local start=$SECONDS
    parallel --will-cite --halt now,fail=1 -j "$parallel" < "$file"
    printf '%s\t%s\tran\n' "$name" "$((SECONDS - start))" >> "$times"
}

trainer=$(q "$bin/trainer")

# 1 TD3 behavior controller.
job 1-td3.jobs "$td3/td3_best.safetensors" "$trainer td3 --preset $preset --seed $td3_seed --out $(q "$td3")"
# 2 The frozen log, recorded from the node graph; 2b the σ = 0.3 sensitivity log (same TD3 checkpoint and
# episodes, more exploration noise): recorded and inspected so the report can say how the log's quality
# moves with σ; not trained on by the protocol. Each is a whole fleet over DDS: one job at a time.
collect="$(q "$root/launch_scripts/collect.sh") --preset $preset --checkpoint $(q "$td3/td3_best.safetensors") --no-build"
job 2-log.jobs "$log/metadata.yaml" "$collect --out $(q "$log")"
[ "$preset" = smoke ] || job 2-log.jobs "${log}_sigma0.3/metadata.yaml" "$collect --sigma 0.3 --out $(q "${log}_sigma0.3")"
# 2c The log's beam labels, computed once on both cores and cached for every training run (labels is
# the cache), and the log's beam headroom.
labels="$runs/../labels"
job 2c-labels.jobs "$results/headroom_log.json" "$trainer headroom --bag $(q "$log") --preset $preset --label-cache $(q "$labels") --label-threads $parallel --out $(q "$results/headroom_log.json") > $(q "$results/headroom_log.txt")"
# 3 Offline training, seed by seed so every method has seed 1 first (a finished run is not redone, an
# interrupted one resumes).
for seed in $seeds; do for algo in $methods; do
    out="$runs/$algo/seed$seed"
    grep -q '"done": true' "$out/state/run.json" 2>/dev/null && continue
    echo "mkdir -p $(q "$runs/$algo") && $trainer train --algo $algo --bag $(q "$log") --preset $preset --seed $seed --threads 1 --label-cache $(q "$labels") --label-threads 1 --no-ros --out $(q "$out") > $(q "$out.log") 2>&1" >> "$jobs_dir/3-train.jobs"
done; done
# 4 Evaluation: every method × seed, TD3 and the heuristic, per protocol (`trainer evaluate` writes its
# file whole or not at all, so an interrupted job leaves nothing that looks finished).
# protocol DIR SUPPORT ARGS...: SUPPORT (the support-test flags, or "") goes to all but the heuristic.
protocol() {
    local dir=$1 support=$2; shift 2
    local policies=()
    for seed in $seeds; do for algo in $methods; do
        policies+=("${algo}_seed$seed=$runs/$algo/seed$seed/$checkpoint.safetensors")
    done; done
    policies+=("td3=$td3/td3_best.safetensors" "heuristic=heuristic")
    # The beam references (trainer plan's beam_references, NAME=PREFIXBASE) on the main table's protocol only.
    if [ "$(basename "$dir")" = "$random_protocol" ]; then
        local reference
        for reference in $beam_references; do
            local name=${reference%%=*} spec=${reference#*=}
            local base=${spec##*:}
            [ "$base" = td3 ] && base=$td3/td3_best.safetensors
            policies+=("$name=${spec%:*}:$base")
        done
    fi
    for entry in "${policies[@]}"; do
        local name=${entry%%=*} policy=${entry#*=} flags="$*"
        [ "$name" = heuristic ] || flags="$flags $support"
        local out="$dir/$name.json"
        job 4-evaluate.jobs "$out" "mkdir -p $(q "$dir") && $trainer evaluate --policy $(q "$policy") $flags --out $(q "$out") > $(q "${out%.json}.log") 2>&1"
    done
}
while read -r folder support n uavs scene; do
    flags=(--episodes "$n" --uavs "$uavs")
    [ "$scene" = - ] || flags+=(--roads "$(q "$scenes_dir/$scene.yaml")")
    if [ "$support" = yes ]; then support="--support-bag $(q "$log")"; else support=""; fi
    protocol "$results/eval/$folder" "$support" "${flags[@]}"
done <<< "$protocol_lines"
# 4b The share of the log's beam headroom each run's beams capture at the log's states, on the log episodes
# its training held out (one job: the log is read once).
headroom_policies=""
for seed in $seeds; do for algo in $methods; do
    headroom_policies="$headroom_policies --policy ${algo}_seed$seed=$(q "$runs/$algo/seed$seed/$checkpoint.safetensors")"
done; done
job 4b-headroom.jobs "$results/headroom.json" "$trainer headroom --bag $(q "$log") --preset $preset --label-cache $(q "$labels") --held-out --policy td3=$(q "$td3/td3_best.safetensors")$headroom_policies --out $(q "$results/headroom.json") > $(q "$results/headroom.txt")"
# 5 The critic probe of every trained run (log data only: can its critics rank beam corrections?) and one
# representative STAR-CRDT rollout on the dense road scene (the paper's Fig. 8); 6 the report.
probe_runs=""
for seed in $seeds; do for algo in $methods; do probe_runs="$probe_runs --run $(q "$runs/$algo/seed$seed")"; done; done
probe=$(q "$results/critic_probe")
job 5-probe.jobs "$results/critic_probe.md" "$trainer critic-probe --bag $(q "$log") --out $probe.json$probe_runs > $probe.md.tmp && mv $probe.md.tmp $probe.md"
trajectory="$results/plots/road_trajectory.png"
job 5-probe.jobs "$trajectory" "$trainer trajectory --policy $(q "$runs/$deployed_method/seed$first_seed/$checkpoint.safetensors") --roads $(q "$scenes_dir/$trajectory_scene.yaml") --out $(q "$trajectory") >&2"
echo "$trainer report --results $(q "$results") --runs $(q "$runs") --preset $preset --td3 $(q "$td3") --log $(q "$log")" > "$jobs_dir/6-report.jobs"

if [ -n "$write_jobs" ]; then
    cat > "$jobs_dir/run.sh" <<RUN
#!/usr/bin/env bash
# The remaining jobs of \`pipeline.sh --preset $preset\`, stage by stage through GNU parallel. Arguments go to
# parallel, e.g. \`-j 4\` or \`--sshlogin 8/host1,8/host2\` (the repository and results on a shared folder).
set -euo pipefail
for f in "\$(dirname "\$0")"/*.jobs; do
    echo "[jobs] \$f: \$(grep -c . "\$f") jobs" >&2
    parallel --will-cite --halt now,fail=1 "\$@" < "\$f"
done
RUN
    chmod +x "$jobs_dir/run.sh"
    if ((slurm)); then
        submit="$jobs_dir/submit.sh"
        printf '#!/usr/bin/env bash\n# Submits one Slurm job array per stage, each after the one before succeeded.\nset -euo pipefail\ncd "$(dirname "$0")"\nprev=""\n' > "$submit"
        for f in "$jobs_dir"/*.jobs; do
            stage_name=$(basename "$f" .jobs) count=$(grep -c . "$f")
            cat > "$jobs_dir/$stage_name.sbatch" <<SBATCH
#!/usr/bin/env bash
#SBATCH --job-name=aeris-$stage_name
#SBATCH --array=1-$count
#SBATCH --cpus-per-task=1
#SBATCH --output=$jobs_dir/slurm-$stage_name-%a.out
# Job \$SLURM_ARRAY_TASK_ID of $(basename "$f"): one line, self-contained and idempotent.
set -euo pipefail
line=\$(sed -n "\${SLURM_ARRAY_TASK_ID}p" $(q "$f"))
exec bash -c "\$line"
SBATCH
            echo "prev=\$(sbatch --parsable \${prev:+--dependency=afterok:\$prev} $stage_name.sbatch)" >> "$submit"
            echo "echo \"submitted $stage_name: \$prev\"" >> "$submit"
        done
        chmod +x "$submit"
        say "wrote $(cat "$jobs_dir"/*.jobs | grep -c .) jobs, their sbatch scripts and $submit"
    else
        say "wrote $(cat "$jobs_dir"/*.jobs | grep -c .) jobs to $jobs_dir (run: $jobs_dir/run.sh -j N)"
    fi
    exit 0
fi

# Collections of a fleet over DDS run one at a time; everything else --parallel at a time.
run_stage "1 TD3 behavior controller" 1-td3.jobs
grep -q "trainer td3" "$commands" || echo "trainer td3 --preset $preset --seed $td3_seed --out $td3" >> "$commands"
parallel_all=$parallel parallel=1
run_stage "2 frozen logs (collect.sh)" 2-log.jobs
parallel=$parallel_all
grep -q "collect.sh" "$commands" || echo "launch_scripts/collect.sh --preset $preset --checkpoint $td3/td3_best.safetensors --out $log" >> "$commands"
run_stage "2c beam labels and the log's headroom" 2c-labels.jobs
grep -q "trainer headroom" "$commands" || echo "trainer headroom --bag $log --preset $preset --label-cache $labels --out $results/headroom_log.json   # with --held-out --policy NAME=RUN/$checkpoint.safetensors ...: $results/headroom.json" >> "$commands"
run_stage "3 offline training" 3-train.jobs
grep -q "trainer train" "$commands" || echo "trainer train --algo ALGO --bag $log --preset $preset --seed SEED --threads 1 --out $runs/ALGO/seedSEED   # ALGO in $methods, SEED in $seeds" >> "$commands"
run_stage "4 evaluation" 4-evaluate.jobs
run_stage "4b captured beam headroom" 4b-headroom.jobs
grep -q "trainer evaluate" "$commands" || echo "trainer evaluate --policy RUN/$checkpoint.safetensors --episodes $episodes --support-bag $log --out $results/eval/$random_protocol/ALGO_seedSEED.json   # scale: --uavs M --episodes $scale_episodes; roads: --roads launch_scripts/scenes/SCENE.yaml --uavs M --episodes $scale_episodes" >> "$commands"
run_stage "5 critic probe and road trajectory" 5-probe.jobs
grep -q "trainer critic-probe" "$commands" || echo "trainer critic-probe --bag $log --run RUN ... --out $results/critic_probe.json   # every trained run" >> "$commands"
grep -q "trainer trajectory" "$commands" || echo "trainer trajectory --policy $runs/$deployed_method/seed$first_seed/$checkpoint.safetensors --roads $scenes_dir/$trajectory_scene.yaml --out $trajectory" >> "$commands"
start=$SECONDS
bash "$jobs_dir/6-report.jobs"
printf '6 report\t%s\tran\n' "$((SECONDS - start))" >> "$times"
grep -q "trainer report" "$commands" || echo "trainer report --results $results --runs $runs --preset $preset --td3 $td3 --log $log" >> "$commands"

if ((export_default)); then
    models="$root/launch_scripts/models"
    mkdir -p "$models"
    cp "$runs/$deployed_method/seed$embedded_seed/$checkpoint.safetensors" "$models/${deployed_method}_m${log_uavs}_$preset.safetensors"
    cp "$runs/$deployed_method/seed$embedded_seed/$checkpoint.json" "$models/${deployed_method}_m${log_uavs}_$preset.json"
    say "exported $models/${deployed_method}_m${log_uavs}_$preset.safetensors"
fi
say "done: $results/REPORT.md"
