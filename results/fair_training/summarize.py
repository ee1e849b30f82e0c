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

print("\n| log (training seed 1) | BC own-history MSE | DT own-history MSE | DT ≤ BC |\n|---|---|---|---|")
for label, bc_run, dt_run in [("cpu log (residual TD3)", "bc/seed1", "dt_s6_time_none/seed1"),
                              ("heuristic σ 0.3 log", "heur_bc/seed1", "heur_dt/seed1")]:
    b, d = mse(f"{RUNS}/{bc_run}"), mse(f"{RUNS}/{dt_run}")
    ok = "" if b is None or d is None else ("yes" if d <= b else "no")
    fmt = lambda v: "–" if v is None else f"{v:.4f}"
    print(f"| {label} | {fmt(b)} | {fmt(d)} | {ok} |")

def returns(run):
    return load(f"{run}/validation_eval.json", lambda d: [e["episode_return"] for e in d["episodes"]])

def t95(n):  # two-sided 95% Student t quantile (df = n - 1), enough digits for a table
    table = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 10: 2.228, 20: 2.086, 30: 2.042, 49: 2.010, 99: 1.984}
    df = n - 1
    return table.get(df) or next((v for k, v in sorted(table.items()) if k >= df), 1.96)

context1 = {1: f"{RUNS}/dt_s6_time_none/seed1", 2: f"{RUNS}/dt_final/seed2"}
variants = ["ctx4_plain", "ctx4_history_dropout", "ctx4_no_past_feedback", "ctx4_last_target", "ctx4_history_noise"]
print("\nLocal history (DT, TD3 validation episodes 0..50, paired with context 1 on the same seed and episode):\n")
print("| variant | seed 1 mean return | seed 2 mean return | paired Δ vs context 1 (pairs) | 95% interval |")
print("|---|---|---|---|---|")
base = {s: returns(r) for s, r in context1.items()}
print(f"| context 1 | {statistics.mean(base[1]) if base[1] else float('nan'):.2f} | "
      f"{statistics.mean(base[2]) if base[2] else float('nan'):.2f} | – | – |")
for v in variants:
    cells, diffs = [], []
    for s in (1, 2):
        r = returns(f"{RUNS}/{v}/seed{s}")
        cells.append("–" if r is None else f"{statistics.mean(r):.2f}")
        if r is not None and base[s] is not None:
            diffs += [a - b for a, b in zip(r, base[s])]
    if len(diffs) > 1:
        m, h = statistics.mean(diffs), t95(len(diffs)) * statistics.stdev(diffs) / len(diffs) ** 0.5
        print(f"| {v} | {cells[0]} | {cells[1]} | {m:+.2f} ({len(diffs)}) | [{m - h:+.2f}, {m + h:+.2f}] |")
    else:
        print(f"| {v} | {cells[0]} | {cells[1]} | – | – |")
