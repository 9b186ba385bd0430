"""The pendulum's fitted value against the HJB's grid solution (docs/fvi.md, issue 31's check of
correctness independent of learning).

    python benchmarks/fvi_vs_grid.py [--population 16] [--points 256 257] [--margin 0.5]
        [--figure docs/figures/fvi_pendulum_vs_grid.png] [--extra KEY=VALUE ...] [--threads 1]

Trains ``python train.py experiment=pendulum_fvi`` (its config, in-process), solves the same
problem (reward ``cos(theta)`` less the action cost of ``policy.c``, ``tau_v``, the plant's
dynamics) by ``classic.hjb_grid`` on ``|omega| <= 2 omega_max`` (the swing-up leaves the plant's
box; a grid clamped there would brake for free), and compares the two over the plant's box
``|theta| <= pi``, ``|omega| <= omega_max - margin``. Prints, per learner, the largest, the
95th-percentile and the mean absolute difference as shares of the grid value's range there, and
draws learner 0's value beside the grid's.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir

from torch_ctrl import experiments
from torch_ctrl.classic import hjb_grid
from torch_ctrl.experiments import _ct_build as build
from torch_ctrl.experiments import _fvi
from torch_ctrl.viz import fvi as viz_fvi

ROOT = Path(__file__).resolve().parents[1]


def compare(value, grid: hjb_grid.GridValue, omega_max: float, points: int = 121
            ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, tuple[torch.Tensor, ...]]:
    """Per learner: largest, 95th-percentile and mean |V - V_grid| / range over the box, and the
    two values of learner 0 with their axes."""
    theta = torch.linspace(-math.pi, math.pi, points, dtype=torch.float64)
    omega = torch.linspace(-omega_max, omega_max, points, dtype=torch.float64)
    x = torch.cartesian_prod(theta, omega)
    ref = grid(x)
    with torch.no_grad():
        v = value(x[None].expand(value.population, -1, -1).to(next(value.parameters())))[..., 0]
    err = (v.double() - ref).abs() / float(ref.max() - ref.min())
    shape = (points, points)
    return (err.amax(1), err.quantile(0.95, dim=1), err.mean(1),
            (v[0].double().reshape(shape), ref.reshape(shape), theta, omega))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--population", type=int, default=16)
    ap.add_argument("--points", type=int, nargs=2, default=(256, 257))
    ap.add_argument("--margin", type=float, default=0.5, help="rad/s left out at |omega| max")
    ap.add_argument("--figure", default=str(ROOT / "docs" / "figures" /
                                            "fvi_pendulum_vs_grid.png"))
    ap.add_argument("--extra", nargs="*", default=[], help="more overrides of the run")
    ap.add_argument("--threads", type=int, default=1, help="torch threads (2 thrash beside "
                    "another process on a 2-core machine)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    overrides = ["experiment=pendulum_fvi", f"population={args.population}",
                 "logger.figures=false", "logger.tensorboard=false", *args.extra]
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=overrides)
    experiments.validate(cfg)
    trainer, _, _ = _fvi.build_run(cfg)
    trainer.run()
    plant = trainer.plant
    rho = build.reward_rate(cfg, plant, plant.u_max)      # the learner's own reward rate
    start = time.perf_counter()
    grid = hjb_grid.solve(plant.f, rho, [-math.pi, -2 * plant.omega_max],
                          [math.pi, 2 * plant.omega_max], plant.periodic, plant.u_max,
                          float(cfg.learner.tau_v), points=tuple(args.points))
    grid_s = time.perf_counter() - start
    top, mid, mean, (v0, ref0, theta, omega) = compare(trainer.value, grid,
                                                       plant.omega_max - args.margin)
    held = trainer.history["held"][:, trainer.completed - 1]
    print(f"{' '.join(overrides)}: {trainer.train_s:.1f} s training ({trainer.test_s:.1f} s of "
          f"greedy tests beside), final tests held {int(held.sum())}/{trainer.P}; grid {args.points[0]} x "
          f"{args.points[1]} over |omega| <= {2 * plant.omega_max:g} in {grid_s:.1f} s")
    print(f"compared over |theta| <= pi, |omega| <= {plant.omega_max - args.margin:g} "
          f"(shares of the grid value's range there)")
    print("| learner | largest | 95th percentile | mean |")
    print("| ---: | ---: | ---: | ---: |")
    for i in range(trainer.P):
        print(f"| {i} | {top[i]:.3f} | {mid[i]:.3f} | {mean[i]:.3f} |")
    print(f"fvi_vs_grid: largest over learners {top.max():.3f}, 95th percentile "
          f"{mid.max():.3f}, mean {mean.max():.3f}")
    if args.figure:
        extent = (float(theta[0]), float(theta[-1]), float(omega[0]), float(omega[-1]))
        fig = viz_fvi.beside(v0.numpy(), ref0.numpy(), extent, ("theta [rad]", "omega [rad/s]"),
                             ("fitted value (learner 0)", "HJB grid solution"))
        Path(args.figure).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.figure, dpi=110)
        print(f"figure: {args.figure}")


if __name__ == "__main__":
    main()
