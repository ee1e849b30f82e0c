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
