#!/usr/bin/env python3
"""#27 background queue (nice 10, one thread, the exp27 trainer): the pre-registered Transformer
settings sweep (seed 1, actor-probe own-history error, keep a change only if >2% lower), then
BC/DT seeds 2-5 with the kept settings, TD3+BC seeds 1-5, and validation-episode flights."""
import json, os, subprocess, copy
ROOT = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "../.."))
EXP = os.path.join(ROOT, "results/local/exp")
T = os.path.join(ROOT, "target/exp27/trainer")
BAG = os.path.join(ROOT, "bags/local/log_cpu_m3")
VAL_SEED = str(0x7D3_0A11)  # TD3_VALIDATION_RUN_SEED (trainer takes decimal)

def sh(args, log):
    with open(log, "w") as f:
        subprocess.run(["nice", "-n", "10"] + args, stdout=f, stderr=subprocess.STDOUT, check=True)

def train(algo, name, cfg, seed):
    out = f"{EXP}/runs/{name}/seed{seed}"
    if os.path.exists(f"{out}/summary.json"):
        return out
    os.makedirs(f"{EXP}/cfg", exist_ok=True)
    path = f"{EXP}/cfg/{name}.yaml"
    json.dump(cfg, open(path, "w"))
    os.makedirs(os.path.dirname(out), exist_ok=True)
    sh([T, "train", "--algo", algo, "--bag", BAG, "--preset", "cpu", "--algo-config", path,
        "--seed", str(seed), "--threads", "1", "--no-ros", "--out", out], out + ".log")
    return out

def probe(run):
    js = run + "/actor_probe.json"
    if not os.path.exists(js):
        sh([T, "actor-probe", "--bag", BAG, "--run", run, "--threads", "1", "--out", js], run + "/actor_probe.log")
    return json.load(open(js))["actors"][0]["own_history"]

def evaluate(run):
    js = run + "/validation_eval.json"
    if not os.path.exists(js):
        sh([T, "evaluate", "--policy", run + "/last.safetensors", "--uavs", "3", "--episodes", "50",
            "--seed", VAL_SEED, "--out", js], run + "/validation_eval.log")
    return js

def log(msg):
    print(msg, flush=True)
    with open(f"{EXP}/sweep_decisions.md", "a") as f:
        f.write(msg + "\n")

best_cfg = {"dt": {"learning_rate": 0.001}, "transformer": {"dropout": 0.0}}
best_mse = probe(f"{EXP}/runs/dt_s3/seed1")
log(f"start: S3 (lr 1e-3, dropout 0) own-history MSE {best_mse:.4f}")
steps = [("dt_s4_clip1", ("dt", "grad_clip", 1.0)),
         ("dt_s5_warm0", ("dt", "warmup_steps", 0)),
         ("dt_s6_time_none", ("transformer", "timestep", "none"))]
for name, (sec, key, val) in steps:
    cand = copy.deepcopy(best_cfg)
    cand.setdefault(sec, {})[key] = val
    mse = probe(train("dt", name, cand, 1))
    keep = mse < 0.98 * best_mse
    log(f"{name}: {sec}.{key}={val} MSE {mse:.4f} vs best {best_mse:.4f} -> {'kept' if keep else 'dropped'}")
    if keep:
        best_cfg, best_mse = cand, mse
json.dump(best_cfg, open(f"{EXP}/cfg/dt_final.json", "w"))
log(f"final DT settings: {json.dumps(best_cfg)}")
for seed in [1, 2, 3, 4, 5]:
    b = probe(train("bc", "bc", {}, seed)) if seed > 1 else probe(f"{EXP}/runs/bc/seed1")
    log(f"bc seed {seed}: own-history MSE {b:.4f}")
for seed in [1, 2, 3, 4, 5]:
    r = train("td3_bc", "td3_bc", {}, seed)
    evaluate(r)
    log(f"td3_bc seed {seed}: trained, validation eval written")
for seed in [1, 2, 3, 4, 5]:
    r = f"{EXP}/runs/bc/seed{seed}"
    evaluate(r)
    log(f"bc seed {seed}: validation eval written")
for seed in [2, 3, 4, 5]:
    d = probe(train("dt", "dt_final", best_cfg, seed))
    log(f"dt_final seed {seed}: own-history MSE {d:.4f}")
log("queue done")
