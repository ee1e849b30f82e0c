#!/usr/bin/env python3
"""#27 queue, part 4 (beside part 2; the exp28 trainer, one thread): (a) DT against BC on a second log,
the heuristic's σ 0.3 log, training seed 1, the actor probe's own-history error; (b) the pre-registered
local-history variants: DT at context 4 plain and with each of four copycat remedies, training seeds 1
and 2, flown on TD3's validation episodes 0..50 beside context 1 on the same seeds (README, "Local
history"). Resumable: finished runs are skipped, a partial run resumes from its state."""
import copy, json, os, sys
ROOT = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "../.."))
sys.argv = [sys.argv[0]]
exec(open(os.path.join(ROOT, "results/fair_training/sweep.py")).read().split("best_cfg = {")[0])
T = os.path.join(ROOT, "target/exp28/trainer")
dt_cfg = json.load(open(f"{EXP}/cfg/dt_final.json"))
CPU_BAG, HEUR_BAG = BAG, os.path.join(ROOT, "bags/local/log_heuristic_s03_m3")

BAG = HEUR_BAG
log(f"heuristic log: bc seed 1 own-history MSE {probe(train('bc', 'heur_bc', {}, 1)):.4f}")
log(f"heuristic log: dt seed 1 own-history MSE {probe(train('dt', 'heur_dt', dt_cfg, 1)):.4f}")
BAG = CPU_BAG

REMEDIES = [("ctx4_plain", {}),
            ("ctx4_history_dropout", {"history_dropout": 0.5}),
            ("ctx4_no_past_feedback", {"past_feedback": False}),
            ("ctx4_last_target", {"targets": "last"}),
            ("ctx4_history_noise", {"history_noise": 0.5})]
context1 = {1: f"{EXP}/runs/dt_s6_time_none/seed1", 2: f"{EXP}/runs/dt_final/seed2"}
for seed in [1, 2]:
    evaluate(context1[seed])
    log(f"dt context 1 seed {seed}: validation eval written")
    for name, remedy in REMEDIES:
        cfg = copy.deepcopy(dt_cfg)
        cfg["transformer"].update({"context": 4, **remedy})
        evaluate(train("dt", name, cfg, seed))
        log(f"{name} seed {seed}: trained, validation eval written")
log("queue4 done")
