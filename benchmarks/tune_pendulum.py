"""Tuning at scale: search the thesis pendulum's learning parameters with the population (issue 13).

    python benchmarks/tune_pendulum.py [--settings 256] [--seeds-per-setting 4] [--trials 10]
        [--top 8] [--validation-seeds 32] [--test-seeds 32] [--seed 0]
        [--save-search PATH | --load-search PATH]

1. Search: ``--settings`` random settings of ``(eta_v, kappa, c, sigma_0, tau_n)`` (log-uniform
   around the thesis values, ``kappa <= tau_v``), each on ``--seeds-per-setting`` seeds, trained
   as ONE population of ``settings x seeds`` learners (seeds 0 ...); score: median first-success
   trial over its seeds (never = ``trials + 1``), then the mean.
2. Validation: the ``--top`` settings again, on ``--validation-seeds`` new seeds (10000 ...),
   each through the config (``python train.py`` overrides); the lowest mean first-success trial
   wins (never = ``trials + 1``: a setting that often fails does not win on a lucky median).
3. Test: the winner and the thesis preset on ``--test-seeds`` seeds used nowhere before (20000 ...),
   through the config: the held-out median first success of both.

The search sets the per-learner values on the built learner, policy and noise (the config takes a
per-learner list for ``eta_v`` only); the backward-Euler forms of the thesis (``learner.integrator
=euler``, ``exploration.discretisation=euler``) are required for that. Prints the tables, the
winner's overrides, and last ``tune_pendulum_heldout_median: thesis=<m> tuned=<m>``.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time
from pathlib import Path

import numpy as np
import torch

from _common import compose_cfg, setup  # noqa: E402
from torch_ctrl.experiments.ct import build_run, first_success  # noqa: E402

THESIS = {"eta_v": 50.0, "kappa": 0.1, "c": 0.1, "sigma_0": 0.5, "tau_n": 0.5}
RANGES = {"eta_v": (10.0, 250.0), "kappa": (0.02, 0.5), "c": (0.02, 0.5),
          "sigma_0": (0.1, 2.0), "tau_n": (0.1, 2.0)}
KEYS = {"eta_v": "learner.eta_v", "kappa": "learner.kappa", "c": "policy.c",
        "sigma_0": "policy.exploration.sigma_0", "tau_n": "policy.exploration.tau_n"}


def sample(n: int, seed: int) -> list[dict[str, float]]:
    """``n`` log-uniform settings (3 significant digits), the thesis setting first."""
    rng = np.random.default_rng(seed)
    out = [dict(THESIS)]
    while len(out) < n:
        out.append({k: float(f"{math.exp(rng.uniform(math.log(lo), math.log(hi))):.3g}")
                    for k, (lo, hi) in RANGES.items()})
    return out


def overrides(setting: dict[str, float]) -> list[str]:
    return [f"{KEYS[k]}={v}" for k, v in setting.items()]


def set_per_learner(trainer, values: dict[str, torch.Tensor], dt: float) -> None:
    """Give learner ``i`` the setting ``values[k][i]`` (the Euler forms of eq. 3.28-3.31 and of
    the noise filter 3.37, as ``ValueLearner`` and ``FilteredNoise`` build them)."""
    learner, policy, noise = trainer.learner, trainer.policy, trainer.noise
    ref = learner.params[0]
    t = {k: v.to(ref) for k, v in values.items()}
    learner.eta_v = t["eta_v"].clone()
    shape = (-1,) + (1,) * (ref.dim() - 1)
    learner.trace_decay = (1 - dt / t["kappa"]).view(shape)
    policy.c = t["c"][:, None]
    noise.sigma_0 = t["sigma_0"]
    noise.keep, noise.gain = (1 - dt / t["tau_n"])[:, None], (dt / t["tau_n"])[:, None]


def search(settings: list[dict], seeds: int, trials: int) -> list[dict]:
    """All settings x seeds as one population; per setting its first-success trials."""
    P = len(settings) * seeds
    cfg = compose_cfg([f"population={P}", "seed=0", f"trials={trials}",
                       "learner.test_trial=false", "learner.early_stop=true"])
    if cfg.learner.integrator != "euler" or cfg.policy.exploration.discretisation != "euler":
        raise SystemExit("the search needs learner.integrator=euler and "
                         "policy.exploration.discretisation=euler")
    trainer, _ = build_run(cfg)
    values = {k: torch.tensor([s[k] for s in settings for _ in range(seeds)],
                              dtype=torch.float64) for k in THESIS}
    set_per_learner(trainer, values, float(cfg.env.dt))
    start = time.perf_counter()
    trainer.run()
    wall = time.perf_counter() - start
    first = first_success(trainer.history["success"])
    print(f"search: {len(settings)} settings x {seeds} seeds = population {P}, {trials} trials, "
          f"{wall:.0f} s ({trainer.learner_steps / wall:,.0f} learner-steps/s)", flush=True)
    out = []
    for k, s in enumerate(settings):
        f = [trials + 1 if v is None else v for v in first[k * seeds:(k + 1) * seeds]]
        out.append({"setting": s, "first": f, "median": statistics.median(f),
                    "mean": statistics.fmean(f)})
    return out


def held_out(setting: dict, population: int, seed: int, trials: int) -> dict:
    """One setting through the config (``python train.py`` overrides) on ``population`` seeds
    from ``seed``: median and mean first-success trial (never = ``trials + 1``)."""
    cfg = compose_cfg([f"population={population}", f"seed={seed}", f"trials={trials}",
                       "learner.test_trial=false", "learner.early_stop=true",
                       *overrides(setting)])
    trainer, _ = build_run(cfg)
    start = time.perf_counter()
    trainer.run()
    first = [trials + 1 if v is None else v for v in first_success(trainer.history["success"])]
    return {"first": first, "median": statistics.median(first), "mean": statistics.fmean(first),
            "success_rate": sum(f <= trials for f in first) / population,
            "wall_s": time.perf_counter() - start}


def _med(v: float, trials: int) -> str:
    return "never" if v > trials else f"{v:g}"


def _fmt(s: dict) -> str:
    return ", ".join(f"{k} {v:g}" for k, v in s.items())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--settings", type=int, default=256)
    ap.add_argument("--seeds-per-setting", type=int, default=4)
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--top", type=int, default=8)
    ap.add_argument("--validation-seeds", type=int, default=32)
    ap.add_argument("--test-seeds", type=int, default=32)
    ap.add_argument("--seed", type=int, default=0, help="seed of the random settings")
    ap.add_argument("--save-search", default=None, help="write the ranked search results here")
    ap.add_argument("--load-search", default=None, help="skip the search: rank from this file")
    args = ap.parse_args()
    setup()
    if args.load_search:
        ranked = json.loads(Path(args.load_search).read_text())
        print(f"search: loaded {len(ranked)} settings from {args.load_search}")
    else:
        ranked = sorted(search(sample(args.settings, args.seed), args.seeds_per_setting,
                               args.trials), key=lambda r: (r["median"], r["mean"]))
    if args.save_search:
        Path(args.save_search).write_text(json.dumps(ranked, indent=1))
    thesis_rank = next(i for i, r in enumerate(ranked) if r["setting"] == THESIS) + 1
    print(f"thesis setting ranks {thesis_rank} of {len(ranked)} in the search")
    print(f"\n| search rank | setting | search median (mean) | validation median (mean), "
          f"{args.validation_seeds} seeds | validation success rate |")
    print("| ---: | --- | ---: | ---: | ---: |")
    validated = []
    for i, r in enumerate(ranked[:args.top]):
        v = held_out(r["setting"], args.validation_seeds, 10000, args.trials)
        validated.append((v["mean"], v["median"], i, r))
        print(f"| {i + 1} | {_fmt(r['setting'])} | {_med(r['median'], args.trials)} "
              f"({r['mean']:.2f}) | {_med(v['median'], args.trials)} ({v['mean']:.2f}) | "
              f"{v['success_rate']:.2f} |", flush=True)
    winner = min(validated, key=lambda t: t[:3])[3]["setting"]
    print(f"\nwinner (lowest validation mean): {' '.join(overrides(winner))}")
    print(f"\n| held-out test ({args.test_seeds} seeds from 20000, {args.trials} trials) | "
          "median first success | mean (never = trials + 1) | success rate | wall [s] |")
    print("| --- | ---: | ---: | ---: | ---: |")
    result = {}
    for name, s in (("thesis", THESIS), ("tuned", winner)):
        r = result[name] = held_out(s, args.test_seeds, 20000, args.trials)
        print(f"| {name}: {_fmt(s)} | {_med(r['median'], args.trials)} | {r['mean']:.2f} | "
              f"{r['success_rate']:.2f} | {r['wall_s']:.0f} |", flush=True)
    print(f"tune_pendulum_heldout_median: thesis={_med(result['thesis']['median'], args.trials)}"
          f" tuned={_med(result['tuned']['median'], args.trials)}")


if __name__ == "__main__":
    main()
