"""What the cart-pole's LQR start (``init=lqr``, docs/plants.md) holds before any learning: the
greedy policy on the start alone, without noise, from random near-upright states, for 20 s.

    python benchmarks/cartpole_lqr_start.py
    python benchmarks/cartpole_lqr_start.py --extra env.track_cost=0     # no track cost
    python benchmarks/cartpole_lqr_start.py --checkpoint outputs/<run>/checkpoint.pt

Rows: the preset's start (the LQR value of eq. 3.16's reward ``g(x) - h(u)``, ``R = c/u_max``),
the value TD would keep for the same greedy law (the learner's reward is ``g(x)`` alone: the
Riccati equation with ``R/2``), and the zero start. Columns: start boxes ``|theta| <= a``,
``|omega| <= b`` (``x = v = 0``); each cell the fraction of 64 starts held up (``|theta| <
pi/4``, on the track) for the whole 20 s. With ``--checkpoint`` (a run of the preset) it also
prints what TD made of the start: the value and its gradient at the goal, the start's and the
checkpoint's (median over the learners).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from _common import compose_cfg, setup
from torch_ctrl.classic import lqr
from torch_ctrl.ct import shaping
from torch_ctrl.experiments import _ct_build as build
from torch_ctrl.experiments import _plant, ct
from torch_ctrl.io import load_checkpoint

BOXES = ((0.2, 0.5), (0.4, 1.0), (0.6, 2.0))
STARTS, STEPS = 64, 1000


def held(value, policy, plant, box: tuple[float, float], starts: int = STARTS,
         steps: int = STEPS) -> float:
    """Fraction of ``starts`` greedy trials (no learning, no noise; ``x = v = 0``, ``|theta|``
    and ``|omega|`` uniform within ``box``, split over the learners) that stay up and on the
    track for ``steps`` steps (tests/ct/test_lqr.py uses it too)."""
    gen = torch.Generator().manual_seed(1)
    x = torch.zeros(starts, 4, dtype=torch.float64)
    for j, half in zip((2, 3), box):
        x[:, j] = (torch.rand(starts, generator=gen, dtype=torch.float64) * 2 - 1) * half
    x = x.reshape(value.population, -1, 4).to(next(value.parameters()).dtype)
    up = torch.ones(x.shape[:2], dtype=torch.bool)
    for _ in range(steps):
        with torch.enable_grad():
            xr = x.requires_grad_(True)
            (grad_x,) = torch.autograd.grad(value(xr).sum(), xr)
        u = policy.act(x.reshape(-1, 4), grad_x.reshape(-1, 4)).reshape(*x.shape[:2], 1)
        x = plant.integrate(x.detach(), u)
        up &= ~plant.failed(x) & plant.goal(x)
    return float(up.double().mean())


def at_goal(trainer, tag: str) -> None:
    """The median over learners of ``V`` and ``|dV/dx|`` at the goal (upright, at rest)."""
    value = trainer.learner.value
    x = torch.zeros(value.population, 1, 4, dtype=next(value.parameters()).dtype,
                    requires_grad=True)
    with torch.enable_grad():
        v = value(x)
        (g,) = torch.autograd.grad(v.sum(), x)
    grad = ", ".join(f"{e:.3f}" for e in g[:, 0].abs().median(0).values.tolist())
    print(f"{tag}: V(goal) {v[:, 0, 0].median():.3f}, |dV/dx| at the goal ({grad})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", type=Path, help="a known-model run of the preset: TD's "
                    "change at the goal")
    ap.add_argument("--extra", nargs="*", default=[], help="more overrides of the preset, e.g. "
                    "env.track_cost=0")
    args = ap.parse_args()
    setup()
    if args.checkpoint:
        cfg = compose_cfg(["experiment=cartpole_swingup", "trainer.compile=false"])
        trainer, _ = ct.build_run(cfg)
        at_goal(trainer, "start")
        trainer.load_state_dict(load_checkpoint(args.checkpoint)["state"]["trainer"])
        at_goal(trainer, str(args.checkpoint))
        return
    cfg = compose_cfg(["experiment=cartpole_swingup", "population=4", "trainer.compile=false",
                       *args.extra])
    plant = _plant.build_plant(cfg)
    trainer, _ = ct.build_run(cfg)
    value, policy = trainer.learner.value, trainer.policy
    c, tau = float(cfg.policy.c), float(cfg.learner.tau_v)
    goal = torch.zeros(4, dtype=torch.float64)
    a, b, q, r_goal = lqr.linearise(plant.f, plant.reward, goal, 1)
    r = torch.eye(1, dtype=torch.float64) * (c / plant.u_max)
    rows = {"LQR value of eq. 3.16 (R = c/u_max: the preset)": None,
            "TD's fixed point for the greedy rule (R/2)": r / 2, "zero start": "zero"}
    print("| start | " + " | ".join(f"abs(theta) <= {t}, abs(omega) <= {o}" for t, o in BOXES)
          + " |")
    print("| --- |" + " --- |" * len(BOXES))
    for name, weight in rows.items():
        if weight == "zero":
            with torch.no_grad():
                value.weight.zero_()
        elif weight is not None:
            p = lqr.discounted_riccati(a, b, q, weight, tau)
            target = lqr.value_target(p, goal, plant.periodic, tau * r_goal, 0.0)
            one = build.build_approximator(cfg.approximator, 1, plant.state_low,
                                           plant.state_high, plant.periodic, 1, [], torch.float64,
                                           torch.device("cpu"))
            shaping.start_at(value, one, target, goal[None])
        cells = [f"{held(value, policy, plant, box):.2f}" for box in BOXES]
        print(f"| {name} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
