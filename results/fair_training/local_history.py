#!/usr/bin/env python3
"""The local-history rule's table from the runs queue6.py kept (results/fair_training/local_history/RUN/seedN):
each context-4 variant's mean return on TD3's validation episodes 0..50 per training seed, and its
paired difference from context 1 over the (seed, episode) pairs that exist, with a 95% Student t
interval (scipy-free: the t quantile from the standard library's NormalDist is refined by a
Cornish-Fisher step, exact to 3 decimals for df >= 10). The rule (README "Local history"): the variant
with the highest mean return replaces context 1 if its paired mean difference over the 100 pairs is
at least 0; otherwise context 1 stays. Printed as markdown; the decision only once all runs exist."""
import json, math, os, statistics
from statistics import NormalDist

KEEP = os.path.join(os.path.dirname(os.path.abspath(__file__)), "local_history")
VARIANTS = ["ctx4_plain", "ctx4_history_noise", "ctx4_last_target", "ctx4_history_dropout", "ctx4_no_past_feedback"]
SEEDS = [1, 2]


def returns(name, seed):
    try:
        with open(f"{KEEP}/{name}/seed{seed}/validation_eval.json") as f:
            return [e["episode_return"] for e in json.load(f)["episodes"]]
    except OSError:
        return None


def t975(df):
    z = NormalDist().inv_cdf(0.975)
    g1 = (z ** 3 + z) / 4
    g2 = (5 * z ** 5 + 16 * z ** 3 + 3 * z) / 96
    g3 = (3 * z ** 7 + 19 * z ** 5 + 17 * z ** 3 - 15 * z) / 384
    return z + g1 / df + g2 / df ** 2 + g3 / df ** 3


def interval(diffs):
    mean = statistics.mean(diffs)
    half = t975(len(diffs) - 1) * statistics.stdev(diffs) / math.sqrt(len(diffs))
    return mean, half


base = {s: returns("dt_final", s) for s in SEEDS}
fmt = lambda v: "–" if v is None else f"{statistics.mean(v):.2f}"
print("| variant | seed 1 mean return | seed 2 mean return | paired Δ vs context 1 (pairs) | 95% interval |")
print("|---|---|---|---|---|")
print(f"| context 1 | {fmt(base[1])} | {fmt(base[2])} | – | – |")
complete, best = True, None
for name in VARIANTS:
    runs = {s: returns(name, s) for s in SEEDS}
    diffs = [a - b for s in SEEDS if runs[s] and base[s] for a, b in zip(runs[s], base[s])]
    complete &= all(runs[s] and base[s] for s in SEEDS)
    cell = "–", "–"
    if len(diffs) >= 2:
        mean, half = interval(diffs)
        cell = f"{mean:+.2f} ({len(diffs)})", f"[{mean - half:+.2f}, {mean + half:+.2f}]"
        pooled = statistics.mean(v for s in SEEDS if runs[s] for v in runs[s])
        if best is None or pooled > best[1]:
            best = (name, pooled, mean)
    print(f"| {name} | {fmt(runs[1])} | {fmt(runs[2])} | {cell[0]} | {cell[1]} |")
if complete and best:
    name, pooled, mean = best
    verdict = f"`{name}` replaces context 1" if mean >= 0 else "context 1 stays"
    print(f"\nRule: the highest mean return is `{name}` ({pooled:.2f} over both seeds); its paired mean "
          f"difference is {mean:+.2f}, so {verdict}.")
else:
    print("\nRule: not decided (not every run has finished).")
