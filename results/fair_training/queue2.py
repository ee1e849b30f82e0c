#!/usr/bin/env python3
"""#27 queue, part 2 (after the settings sweep; the exp28 trainer: critic actions floored at 0.5):
BC seeds 2-5, DT seeds 2-5 with the kept settings, TD3+BC seeds 1-5, validation-episode flights of
BC and TD3+BC (TD3's validation run seed, episodes 0..50)."""
import json, os, sys
ROOT = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "../.."))
sys.argv = [sys.argv[0]]
exec(open(os.path.join(ROOT, "results/fair_training/sweep.py")).read().split("best_cfg = {")[0])
T = os.path.join(ROOT, "target/exp28/trainer")
best_cfg = json.load(open(f"{EXP}/cfg/dt_final.json"))
for seed in [2, 3, 4, 5]:
    log(f"bc seed {seed}: own-history MSE {probe(train('bc', 'bc', {}, seed)):.4f}")
for seed in [2, 3, 4, 5]:
    log(f"dt_final seed {seed}: own-history MSE {probe(train('dt', 'dt_final', best_cfg, seed)):.4f}")
for seed in [1, 2, 3, 4, 5]:
    evaluate(train("td3_bc", "td3_bc", {}, seed))
    log(f"td3_bc seed {seed}: trained, validation eval written")
for seed in [1, 2, 3, 4, 5]:
    evaluate(f"{EXP}/runs/bc/seed{seed}")
    log(f"bc seed {seed}: validation eval written")
log("queue2 done")
