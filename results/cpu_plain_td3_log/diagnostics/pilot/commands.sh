#!/usr/bin/env bash
# How the pilot was run (results/local/pilot.sh, `pilot.sh 0`): a one-seed pilot on the new log, evaluated on TD3's validation episodes
# (run seed 0x7D30A11 = 131271185), never the held-out evaluation episodes.
set -euo pipefail
cd "$(git rev-parse --show-toplevel)"
kappa=$1
bin=target/release
log=bags/local/log_cpu_m3
runs=results/local/pilot/runs
out=results/cpu/diagnostics/pilot
mkdir -p "$runs" "$out"
printf 'star_crdt:\n  uncertainty_kappa: %s\n' "$kappa" > results/local/pilot/star.yaml
# train NAME ALGO [ARGS...]
train() { $bin/trainer train --algo "$2" --bag $log --preset cpu --seed 1 --threads 1 --no-ros --out "$runs/$1" "${@:3}" > "$runs/$1.log" 2>&1; }
train star_crdt star_crdt --algo-config results/local/pilot/star.yaml & train crdt crdt & wait
train bc bc & train td3_bc td3_bc & wait
printf 'star_crdt:\n  uncertainty_kappa: 0.5\n' > results/local/pilot/star_k05.yaml
train star_crdt_k05 star_crdt --algo-config results/local/pilot/star_k05.yaml &
for p in heuristic results/local/td3_cpu/td3_best.safetensors; do
    name=$(basename "$p" .safetensors)
    $bin/trainer evaluate --policy "$p" --episodes 20 --seed 131271185 --out "$out/$name.json" > "$out/$name.txt" 2>&1
done
for a in star_crdt crdt bc td3_bc; do
    $bin/trainer evaluate --policy "$runs/$a/last.safetensors" --episodes 20 --seed 131271185 --out "$out/$a.json" > "$out/$a.txt" 2>&1
done
wait
$bin/trainer evaluate --policy "$runs/star_crdt_k05/last.safetensors" --episodes 20 --seed 131271185 --out "$out/star_crdt_k05.json" > "$out/star_crdt_k05.txt" 2>&1
echo done

# The other four methods, afterwards (results/local/pilot2.sh):
# cd "$(git rev-parse --show-toplevel)"
# bin=target/release
# log=bags/local/log_cpu_m3
# runs=results/local/pilot/runs
# out=results/cpu/diagnostics/pilot
# train() { $bin/trainer train --algo "$2" --bag $log --preset cpu --seed 1 --threads 1 --no-ros --out "$runs/$1" "${@:3}" > "$runs/$1.log" 2>&1; }
# evaluate() { $bin/trainer evaluate --policy "$runs/$1/last.safetensors" --episodes 20 --seed 131271185 --out "$out/$1.json" > "$out/$1.txt" 2>&1; }
# (train dt dt && evaluate dt) & (train omar omar && evaluate omar) &
# (train crr crr && evaluate crr && train omiga omiga && evaluate omiga) &
# wait
# echo done

# Pilots 2-4 (2026-12-15, sixth session), same log, seed 1, cpu preset, last checkpoints, the same 20 TD3
# validation episodes; scripts kept in results/local/:
#   pilot_noact.sh  DT, CRDT, STAR-CRDT with transformer.past_actions: false (dt_noact, crdt_noact, star_crdt_noact)
#   rtg.sh dt_noact star_crdt_noact   the same weights with the sidecar's target_return set to 70 / 150 / 250
#                                     (the log's mean / ... / best local return is 70.6 / - / 502.9) -> rtg/
#   pilot_ctx.sh    DT without action tokens at context 5 and 1 (dt_ctx5, dt_ctx1)
#   pilot_ctx1.sh   CRDT and STAR-CRDT without action tokens at context 1 (crdt_ctx1, star_crdt_ctx1)
# e.g. train dt_noact dt --algo-config <(printf 'transformer:\n  past_actions: false\n')
#      trainer evaluate --policy results/local/pilot/runs/dt_noact/last.safetensors --episodes 20 --seed 131271185 --out dt_noact.json
# The actor probe over the pilots' runs (held-out log slots, log data only):
#   trainer actor-probe --bag bags/local/log_cpu_m3 --run results/local/pilot/runs/{dt,dt_noact,dt_ctx5,dt_ctx1,crdt,crdt_noact,star_crdt,star_crdt_noact,bc,crr,td3_bc,omiga} --out actor_probe.json > actor_probe.md
