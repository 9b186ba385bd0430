"""The cart-pole swing-up (docs/plants.md): 16 learners per seed of the population, the known
model and a learned one, each stopped once every learner has succeeded (or at its trial budget).

    python benchmarks/cartpole_table.py                          # 3 seeds x (known, affine)
    python benchmarks/cartpole_table.py --seeds 0 --models known --trials 100
    python benchmarks/cartpole_table.py --seeds 0 --models known --extra init=zero

Prints a markdown table (success rate, median first success, wall seconds per seed) and last
``success_rate_known: <mean over seeds> | median first success of all <n> learners: <m>``. Targets (issue 19): known model at least 0.9 within
300 trials, median first success within 50; a learned model at least 0.7 within 500.
"""

from __future__ import annotations

import argparse
import statistics

from _common import fmt, setup, train_population
from torch_ctrl.experiments.ct import median_first_success

BUDGET = {"known": 300, "affine": 500, "nrbf": 500}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 100, 200])
    ap.add_argument("--models", nargs="+", default=["known", "affine"], choices=sorted(BUDGET))
    ap.add_argument("--trials", type=int, default=None, help="trial budget (default: 300 known, "
                                                             "500 learned)")
    ap.add_argument("--compile", default="true", choices=["true", "false", "auto"])
    ap.add_argument("--extra", nargs="*", default=[], help="more overrides, e.g. "
                    "policy.exploration.discretisation=euler")
    args = ap.parse_args()
    setup()
    print("| model | seed | success rate | median first success | wall s |")
    print("| --- | --- | --- | --- | --- |")
    rates, firsts = {}, {}
    for model in args.models:
        trials = args.trials or BUDGET[model]
        for seed in args.seeds:
            r = train_population(["experiment=cartpole_swingup", f"model={model}",
                                  f"seed={seed}", f"trials={trials}", "learner.early_stop=true",
                                  f"trainer.compile={args.compile}", "logger=none", *args.extra])
            rates.setdefault(model, []).append(r["success_rate"])
            firsts.setdefault(model, []).extend(r["first_success"])
            print(f"| {model} ({trials} trials) | {seed} | {r['success_rate']:.2f} | "
                  f"{fmt(r['first_success_median'], 1)} | {r['wall_s']:.0f} |", flush=True)
    for model, values in rates.items():
        pooled = median_first_success(firsts[model])
        print(f"success_rate_{model}: {statistics.mean(values):.2f} | median first success of "
              f"all {len(firsts[model])} learners: {fmt(pooled, 1)}")


if __name__ == "__main__":
    main()
