"""Thesis figures without a task of their own: 5.3 (the pendulum's learned value in perspective)
and 7.4-7.5 (the docking rewards of eqs. 7.4-7.6 over the trial bounds).

    PYTHONPATH=. python benchmarks/thesis_figures.py value_surface   # trains 4 learners, ~30 s
    PYTHONPATH=. python benchmarks/thesis_figures.py rewards         # no training
    PYTHONPATH=. python benchmarks/thesis_figures.py value_surface --overrides trials=20

PNGs go to ``--out`` (default docs/figures/): ``pendulum_value_surface.png``,
``docking_reward_{linear,saddle,sqrt}.png``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib.pyplot as plt

from _common import ROOT, compose_cfg, setup
from torch_ctrl.experiments.ct import build_run, first_success
from torch_ctrl.systems.docking.rewards import REWARDS
from torch_ctrl.viz.surfaces import reward_figure, value_surface

# figure 5.3's run: the default config (the thesis pendulum), a small population, eager
PENDULUM = ["population=4", "trials=10", "seed=0", "trainer.compile=false"]


def save(fig: plt.Figure, path: Path) -> None:
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"wrote {path}", flush=True)


def draw_value_surface(out: Path, overrides: list[str]) -> None:
    """Figure 5.3: train the thesis pendulum (``python train.py <PENDULUM + overrides>``) and draw
    learner 0's value."""
    cfg = compose_cfg(PENDULUM + overrides)
    trainer, _ = build_run(cfg)
    trainer.run()
    first = first_success(trainer.history["success"])
    print(f"first success trial per learner: {first}", flush=True)
    save(value_surface(trainer.learner.value, 0, trainer.plant), out / "pendulum_value_surface.png")


def draw_rewards(out: Path, overrides: list[str]) -> None:
    """Figures 7.4-7.5 and eq. 7.6's surface over the bounds of ``experiment=docking_ctrl``."""
    bounds = compose_cfg(["experiment=docking_ctrl", *overrides]).env.bounds
    for name in REWARDS:
        save(reward_figure(name, float(bounds.error), float(bounds.rate)),
             out / f"docking_reward_{name}.png")


FIGURES = {"value_surface": draw_value_surface, "rewards": draw_rewards}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("figures", nargs="+", choices=list(FIGURES))
    parser.add_argument("--out", type=Path, default=ROOT / "docs/figures")
    parser.add_argument("--overrides", nargs="*", default=[],
                        help="config overrides of the run behind the figure")
    args = parser.parse_args()
    setup()
    for name in args.figures:
        FIGURES[name](args.out, args.overrides)


if __name__ == "__main__":
    main()
