#!/usr/bin/env python3
"""#27 queue, part 3 (beside part 2's DT seeds): TD3+BC seeds 1-5 and the flights of TD3+BC and BC on TD3's
validation episodes 0..50 (run seed 0x7D30A11), the exp28 trainer."""
import json, os, sys
ROOT = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "../.."))
exec(open(os.path.join(ROOT, "results/fair_training/sweep.py")).read().split("best_cfg = {")[0])
T = os.path.join(ROOT, "target/exp28/trainer")
for seed in [1, 2, 3, 4, 5]:
    evaluate(train("td3_bc", "td3_bc", {}, seed))
    log(f"td3_bc seed {seed}: trained, validation eval written")
for seed in [1, 2, 3, 4, 5]:
    evaluate(f"{EXP}/runs/bc/seed{seed}")
    log(f"bc seed {seed}: validation eval written")
log("queue3 done")
