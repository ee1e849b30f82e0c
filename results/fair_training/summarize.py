#!/usr/bin/env python3
"""Tables of the #27 queue from results/local/exp/runs: DT vs BC held-out own-history error per seed, and
TD3+BC vs BC mean return on TD3's validation episodes 0..50 per seed (what exists so far)."""
import json, os, statistics
ROOT = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "../.."))
RUNS = os.path.join(ROOT, "results/local/exp/runs")

def load(path, f):
    try:
        return f(json.load(open(path)))
    except (OSError, ValueError, KeyError):
        return None

def mse(run):
    own = load(f"{run}/actor_probe.json", lambda d: d["actors"][0]["own_history"])
    if own is None:  # probed together with the sweep's runs
        sweep = load(os.path.join(ROOT, "results/fair_training/sweep_probe.json"), lambda d: d["actors"]) or []
        own = next((a["own_history"] for a in sweep if a["name"].endswith(f"({os.path.relpath(run, ROOT)})")), None)
    return own

def ret(run):
    return load(f"{run}/validation_eval.json",
                lambda d: statistics.mean(e["episode_return"] for e in d["episodes"]))

dt = {1: f"{RUNS}/dt_s6_time_none/seed1", **{s: f"{RUNS}/dt_final/seed{s}" for s in range(2, 6)}}
print("| seed | BC own-history MSE | DT own-history MSE | DT ≤ BC |\n|---|---|---|---|")
for s in range(1, 6):
    b, d = mse(f"{RUNS}/bc/seed{s}"), mse(dt[s])
    ok = "" if b is None or d is None else ("yes" if d <= b else "no")
    fmt = lambda v: "–" if v is None else f"{v:.4f}"
    print(f"| {s} | {fmt(b)} | {fmt(d)} | {ok} |")
print("\n| seed | BC validation return | TD3+BC validation return |\n|---|---|---|")
for s in range(1, 6):
    b, t = ret(f"{RUNS}/bc/seed{s}"), ret(f"{RUNS}/td3_bc/seed{s}")
    fmt = lambda v: "–" if v is None else f"{v:.2f}"
    print(f"| {s} | {fmt(b)} | {fmt(t)} |")
