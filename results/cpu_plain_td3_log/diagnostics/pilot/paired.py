"""Paired comparison of the pilot's evaluations: per policy, its mean return on the 20 TD3 validation
episodes and its mean per-episode difference to TD3 and to BC with a 95% t-interval (the same episodes for
every policy, so the episode-to-episode spread cancels). Run: python3 paired.py [NAME ...] (default: all)."""
import json, math, statistics, sys, glob, os

here = os.path.dirname(os.path.abspath(__file__))
T_19 = 2.093  # t quantile 0.975, 19 degrees of freedom (20 episodes)

def returns(name):
    with open(os.path.join(here, name + ".json")) as f:
        return [e["episode_return"] for e in json.load(f)["episodes"]]

names = sys.argv[1:] or sorted(os.path.basename(p)[:-5] for p in glob.glob(os.path.join(here, "*.json")) if not p.endswith("actor_probe.json"))
reference = {"TD3": returns("td3_best"), "BC": returns("bc")}
print("| policy | Ret | − TD3 (paired) | − BC (paired) |\n|---|---|---|---|")
for name in names:
    r = returns(name)
    cells = []
    for ref in reference.values():
        d = [a - b for a, b in zip(r, ref)]
        half = T_19 * statistics.stdev(d) / math.sqrt(len(d)) if len(set(d)) > 1 else 0.0
        cells.append(f"{statistics.mean(d):+.1f} ± {half:.1f}")
    print(f"| {name} | {statistics.mean(r):.1f} | {cells[0]} | {cells[1]} |")
