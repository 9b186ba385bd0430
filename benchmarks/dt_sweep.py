"""Both value-learner integrators across controller steps ``dt`` (thesis section 7.3).

    python benchmarks/dt_sweep.py [--population 16] [--trials 30] [--seed 0]

NRBF 15x15 value function, known model, thesis parameters otherwise. For each ``dt`` in
0.01, 0.02, 0.05, 0.1 s and each ``learner.integrator`` (``euler``: the thesis's backward Euler;
``exact``: exact discount and trace decay with the exact trace integral), prints the success rate
within the trial budget and the median first-success trial. Runs stop early once every learner has
succeeded (the success rate within the budget is unchanged by that). Last line:
``dt_sweep_exact_minus_euler_mean_success: value``.
"""

from __future__ import annotations

import argparse

from _common import fmt, setup, train_population

DTS = (0.01, 0.02, 0.05, 0.1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--population", type=int, default=16)
    ap.add_argument("--trials", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    setup()
    base = [f"population={args.population}", f"trials={args.trials}", f"seed={args.seed}",
            "learner.early_stop=true", "learner.test_trial=false"]
    print("| dt [s] | integrator | success rate | median first success | wall [s] |")
    print("| ---: | --- | ---: | ---: | ---: |")
    means = {"euler": [], "exact": []}
    for dt in DTS:
        for integ in ("euler", "exact"):
            r = train_population(base + [f"env.dt={dt}", f"learner.integrator={integ}"])
            means[integ].append(r["success_rate"])
            note = f" ({r['error'][:60]})" if r["error"] else ""
            print(f"| {dt} | {integ} | {r['success_rate']:.2f}{note} | "
                  f"{fmt(r['first_success_median'], 1)} | {r['wall_s']:.0f} |", flush=True)
    diff = sum(means["exact"]) / len(DTS) - sum(means["euler"]) / len(DTS)
    print(f"dt_sweep_exact_minus_euler_mean_success: {diff:+.3f}")


if __name__ == "__main__":
    main()
