#!/usr/bin/env python3
"""#27.5, the local-history rule, from a fresh checkout (2026-12-19). The twelfth and thirteenth sessions'
run folders (results/local/exp, not committed) did not survive into this checkout, and with them every
per-episode return the rule pairs over; so every run of the rule is redone here with one trainer, the one
built from this checkout (`target/release/trainer`), and each run's small outputs are copied into
`results/fair_training/local_history/RUN/seedN/` as soon as it finishes, so a later checkout keeps them.

Stage 0 (once): the behavior controller (the checkpoint committed in results/td3_cpu_rerun, or, where it
is missing, `trainer td3 --preset cpu --seed 1`) and the cpu log (`collect.sh --preset cpu`); the
validation.json and the log's summary are compared with the committed ones (results/td3_cpu_rerun), so a
different controller or log is reported, not hidden. (On 2026-12-19 the retrained TD3 differed from the
2026-12-16 one in results/td3_cpu; see results/td3_cpu_rerun/README.md.)
Stage 1: the rule's twelve runs (context 1 and the five context-4 variants, training seeds 1 and 2), each
trained with the same settings as before (dt_final: lr 1e-3, no dropout, no timestep input) and flown on
TD3's validation episodes 0..50. A worker that several copies can run at once: a job is claimed by creating
`RUN.claim` (a directory, so the claim is atomic); a finished job is skipped. After an interrupted worker,
delete its stale claims (`rm -r results/local/exp6/runs/*/*.claim` with no worker running).

The trainer is `target/exp6/trainer`: on a new checkout, `launch_scripts/build.sh && mkdir -p target/exp6 &&
cp target/release/trainer target/exp6/` (later commits changed no training arithmetic: checkpoints were
compared byte for byte). Start two workers: `nice -n 19 python3 results/fair_training/queue6.py >>
results/local/exp6/queue6.out 2>&1 &` (twice); `python3 results/fair_training/local_history.py` prints the
table."""
import copy, json, os, shutil, subprocess, sys, time

ROOT = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "../.."))
EXP = os.path.join(ROOT, "results/local/exp6")
KEEP = os.path.join(ROOT, "results/fair_training/local_history")
T = os.path.join(ROOT, "target/exp6/trainer")
TD3 = os.path.join(ROOT, "results/local/td3_cpu")
BAG = os.path.join(ROOT, "bags/local/log_cpu_m3")
VAL_SEED = str(0x7D3_0A11)  # TD3_VALIDATION_RUN_SEED (trainer takes decimal)
DT_FINAL = {"dt": {"learning_rate": 0.001}, "transformer": {"dropout": 0.0, "timestep": "none"}}
VARIANTS = [("dt_final", None),
            ("ctx4_plain", {}),
            ("ctx4_history_noise", {"history_noise": 0.5}),
            ("ctx4_last_target", {"targets": "last"}),
            ("ctx4_history_dropout", {"history_dropout": 0.5}),
            ("ctx4_no_past_feedback", {"past_feedback": False})]


def sh(args, log, threads_nice=19):
    with open(log, "w") as f:
        subprocess.run(["nice", "-n", str(threads_nice)] + args, stdout=f, stderr=subprocess.STDOUT, check=True)


def log(msg):
    line = f"{time.strftime('%Y-%m-%dT%H:%MZ', time.gmtime())} {msg}"
    print(line, flush=True)
    os.makedirs(KEEP, exist_ok=True)
    with open(os.path.join(KEEP, "decisions.md"), "a") as f:
        f.write(line + "\n")


def claim(path):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    try:
        os.mkdir(path + ".claim")
        return True
    except FileExistsError:
        return False


def wait_for(path):
    while not os.path.exists(path):
        time.sleep(20)


def stage0():
    if claim(TD3):
        committed = f"{ROOT}/results/td3_cpu_rerun/td3_best"
        if not os.path.exists(f"{TD3}/td3_best.safetensors") and os.path.exists(committed + ".safetensors"):
            # A later checkout: the checkpoint retrained on 2026-12-19 is committed (results/td3_cpu_rerun).
            os.makedirs(TD3, exist_ok=True)
            for ext in [".safetensors", ".json"]:
                shutil.copy(committed + ext, f"{TD3}/td3_best{ext}")
            shutil.copy(f"{ROOT}/results/td3_cpu_rerun/validation.json", f"{TD3}/validation.json")
        if not os.path.exists(f"{TD3}/td3_best.safetensors"):
            sh([T, "td3", "--preset", "cpu", "--seed", "1", "--out", TD3], TD3 + ".log")
        same = json.load(open(f"{TD3}/validation.json")) == json.load(open(f"{ROOT}/results/td3_cpu_rerun/validation.json"))
        log(f"TD3: validation.json {'identical to' if same else 'DIFFERS from'} results/td3_cpu_rerun's")
        if not os.path.exists(f"{BAG}/metadata.yaml"):
            # Not niced: a fleet over DDS in lockstep; a starved actor would make the world fall back.
            with open(BAG + ".collect.log", "w") as f:
                subprocess.run([f"{ROOT}/launch_scripts/collect.sh", "--preset", "cpu",
                                "--checkpoint", f"{TD3}/td3_best.safetensors", "--out", BAG, "--no-build"],
                               stdout=f, stderr=subprocess.STDOUT, check=True)
        summary = subprocess.run([T, "inspect", BAG], capture_output=True, text=True, check=True).stdout
        open(f"{KEEP}/log_cpu_m3_inspect.txt", "w").write(summary)
        committed = open(f"{ROOT}/results/td3_cpu_rerun/log/log_cpu_m3_sigma0.1.txt").read()
        digest = lambda text: next((l for l in text.splitlines() if l.startswith("dataset digest")), "?")
        same = digest(summary) == digest(committed)
        log(f"cpu log collected ({digest(summary)}): {'the same dataset as' if same else 'a DIFFERENT dataset from'} "
            "the committed log (results/td3_cpu_rerun/log); trainer inspect in local_history/log_cpu_m3_inspect.txt")
        open(f"{EXP}/stage0.done", "w").write("done\n")
    wait_for(f"{EXP}/stage0.done")


def run_job(name, remedy, seed):
    out = f"{EXP}/runs/{name}/seed{seed}"
    keep = f"{KEEP}/{name}/seed{seed}"
    if os.path.exists(f"{keep}/validation_eval.json") or not claim(out):
        return
    cfg = copy.deepcopy(DT_FINAL)
    if remedy is not None:
        cfg["transformer"].update({"context": 4, **remedy})
    os.makedirs(f"{EXP}/cfg", exist_ok=True)
    path = f"{EXP}/cfg/{name}.json"
    json.dump(cfg, open(path, "w"))
    start = time.time()
    if not os.path.exists(f"{out}/summary.json"):
        sh([T, "train", "--algo", "dt", "--bag", BAG, "--preset", "cpu", "--algo-config", path, "--seed", str(seed),
            "--threads", "1", "--no-ros", "--out", out], out + ".log")
    trained = time.time()
    sh([T, "evaluate", "--policy", f"{out}/last.safetensors", "--uavs", "3", "--episodes", "50", "--seed", VAL_SEED,
        "--out", f"{out}/validation_eval.json"], f"{out}/validation_eval.log")
    os.makedirs(keep, exist_ok=True)
    for f in ["summary.json", "config.json", "curve.csv"]:
        if os.path.exists(f"{out}/{f}"):
            shutil.copy(f"{out}/{f}", f"{keep}/{f}")
    shutil.copy(f"{out}/validation_eval.json", f"{keep}/validation_eval.json")
    returns = [e["episode_return"] for e in json.load(open(f"{keep}/validation_eval.json"))["episodes"]]
    log(f"{name} seed {seed}: trained in {trained - start:.0f} s, validation mean return "
        f"{sum(returns) / len(returns):.2f} over {len(returns)} episodes")


if __name__ == "__main__":
    os.makedirs(EXP, exist_ok=True)
    stage0()
    for name, remedy in VARIANTS:
        for seed in [1, 2]:
            run_job(name, remedy, seed)
    log(f"queue6 worker {os.getpid()} done")
