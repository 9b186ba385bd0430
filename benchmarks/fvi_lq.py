"""Both learners on the linear-quadratic plant: the value gradient against the discounted Riccati
solution (docs/fvi.md, "The linear-quadratic plant").

    python benchmarks/fvi_lq.py [--population 3] [--seed 0] [--trials 300 700]

The plant is ``systems.double_integrator.DoubleIntegrator`` with ``policy.squash=clip``,
``policy.c=4`` and ``policy.action_cost=true``, so its optimal value is ``-x^T P x``. Printed per
row: each learner's RMS error of ``dV/dx`` over ``|x|, |v| <= 1`` relative to the exact
gradient's RMS, and the training seconds. Rows: fitted value iteration (the test's settings,
``tests/ct/test_fvi_lq.py``) and online TD from zero, with the default NRBF value and with the
goal-peaked one (its recommended TD settings), after each number of ``--trials``, as a new user
would run it.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from hydra import compose, initialize_config_dir

from torch_ctrl import experiments
from torch_ctrl.classic import lqr
from torch_ctrl.experiments import _fvi
from torch_ctrl.experiments import ct
from torch_ctrl.systems.double_integrator import DoubleIntegrator

CONF = Path(__file__).resolve().parents[1] / "conf"
C, TAU_V = 4.0, 1.0
BOX = [1.0, 1.0]             # |x|, |v| <= 1
PLANT = ["env=custom", "env._target_=torch_ctrl.systems.double_integrator.DoubleIntegrator",
         "policy.squash=clip", f"policy.c={C}", "policy.action_cost=true",
         f"learner.tau_v={TAU_V}", "init=zero", "logger.figures=false",
         "logger.tensorboard=false", "logger.progress_every=0", "logger.checkpoint_every=0"]
FVI = ["learner=fvi", "approximator=goal_peaked", "approximator.hidden=[32,32]",
       "learner.iterations=20", "learner.samples=2048", "learner.horizon=20",
       "learner.test_every=0", "dtype=float64"]
TD_VALUES = {"NRBF": [], "goal-peaked 2x32": ["approximator=goal_peaked",
                                               "approximator.hidden=[32,32]"]}


def config(overrides: list[str]):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("config", overrides=[*PLANT, *overrides])
    experiments.validate(cfg)
    return cfg


def fvi_error(population: int, seed: int) -> tuple[list[float], float]:
    trainer, _, _ = _fvi.build_run(config([*FVI, f"population={population}", f"seed={seed}"]))
    trainer.run()
    return lqr.gradient_error(trainer.value, DoubleIntegrator(), C, TAU_V, BOX).tolist(), trainer.train_s


def td_error(population: int, seed: int, trials: int, value: list[str]
             ) -> tuple[list[float], float]:
    cfg = config([*value, f"population={population}", f"seed={seed}", f"trials={trials}"])
    start = time.perf_counter()
    trainer = ct.build_run(cfg)[0]
    trainer.run()
    seconds = time.perf_counter() - start
    return lqr.gradient_error(trainer.learner.value, DoubleIntegrator(), C, TAU_V, BOX).tolist(), seconds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--population", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--trials", type=int, nargs="*", default=[300, 700])
    args = ap.parse_args()
    rows = [("FVI, goal-peaked 2x32, 20 iterations", *fvi_error(args.population, args.seed))]
    rows += [(f"TD from zero, {name}, {n} trials", *td_error(args.population, args.seed, n, value))
             for name, value in TD_VALUES.items() for n in args.trials]
    print("| learner | dV/dx RMS error per learner | training s |")
    print("|---|---|---|")
    for name, errors, seconds in rows:
        print(f"| {name} | {' '.join(f'{100 * e:.1f}%' for e in errors)} | {seconds:.1f} |")
    print(f"fvi_lq max error: {100 * max(rows[0][1]):.1f}%")


if __name__ == "__main__":
    main()
