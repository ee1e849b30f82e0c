#!/usr/bin/env python3
"""#27 queue, part 4 (beside part 2): (a) DT against BC on a second log, the heuristic's σ 0.3 log,
training seed 1, the actor probe's own-history error; (b) the pre-registered local-history variants: DT at
context 4 plain and with each of four copycat remedies, training seeds 1 and 2, flown on TD3's validation
episodes 0..50 beside context 1 on the same seeds (README, "Local history"). A worker that several copies
can run at once: each job is claimed by creating `RUN.claim` (a directory, so
the claim is atomic); a finished run is skipped. After an interrupted worker, delete its stale claims
(`rm -r results/local/exp/runs/*/*.claim` with no worker running) before starting again. The exp28
trainer, one thread, as queue 4."""
import copy, json, os, sys
ROOT = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "../.."))
sys.argv = [sys.argv[0]]
exec(open(os.path.join(ROOT, "results/fair_training/sweep.py")).read().split("best_cfg = {")[0])
T = os.path.join(ROOT, "target/exp28/trainer")
dt_cfg = json.load(open(f"{EXP}/cfg/dt_final.json"))
CPU_BAG, HEUR_BAG = BAG, os.path.join(ROOT, "bags/local/log_heuristic_s03_m3")
REMEDIES = [("ctx4_plain", {}),
            ("ctx4_history_dropout", {"history_dropout": 0.5}),
            ("ctx4_no_past_feedback", {"past_feedback": False}),
            ("ctx4_last_target", {"targets": "last"}),
            ("ctx4_history_noise", {"history_noise": 0.5})]
CONTEXT1 = {1: f"{EXP}/runs/dt_s6_time_none/seed1", 2: f"{EXP}/runs/dt_final/seed2"}

def claim(run):
    os.makedirs(os.path.dirname(run), exist_ok=True)
    try:
        os.mkdir(run + ".claim")
        return True
    except FileExistsError:
        return False

def on_heuristic_log(algo, name, cfg):
    global BAG
    BAG = HEUR_BAG
    try:
        log(f"heuristic log: {algo} seed 1 own-history MSE {probe(train(algo, name, cfg, 1)):.4f}")
    finally:
        BAG = CPU_BAG

jobs = [(f"{EXP}/runs/heur_bc/seed1", lambda: on_heuristic_log("bc", "heur_bc", {})),
        (f"{EXP}/runs/heur_dt/seed1", lambda: on_heuristic_log("dt", "heur_dt", dt_cfg))]
for seed in [1, 2]:
    jobs.append((CONTEXT1[seed] + "/validation_eval", lambda s=seed: (
        evaluate(CONTEXT1[s]), log(f"dt context 1 seed {s}: validation eval written"))))
    for name, remedy in REMEDIES:
        cfg = copy.deepcopy(dt_cfg)
        cfg["transformer"].update({"context": 4, **remedy})
        jobs.append((f"{EXP}/runs/{name}/seed{seed}", lambda n=name, c=cfg, s=seed: (
            evaluate(train("dt", n, c, s)), log(f"{n} seed {s}: trained, validation eval written"))))
for run, job in jobs:
    if claim(run):
        job()
log(f"queue5 worker {os.getpid()} done")
