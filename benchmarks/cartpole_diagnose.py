"""Why a cart-pole learner swings up but does not balance: a trained run's checkpoint, read.

    python benchmarks/cartpole_diagnose.py outputs/<run>/checkpoint.pt [--set KEY=VALUE ...]

From the run's history: per block of 10 trials, the share of trials that ended by a failure (the
track, or over-rotation), the time up of the trials that ran their 20 s, the success rate. From a
greedy test trial of every learner (figure 5.4's): how many learners spin the pole (two turns or
more: time up collected on every pass, with no balancing), and at the steps with the pole near upright (``|theta| < 0.3``), the share
where the force pushes the pole further over (the wrong sign: ``d theta_dd/du * u * theta > 0``),
and the two terms of the policy's argument ``g . dV/dx`` (eq. 3.20): the cart's
``g_v dV/dv`` and the pole's ``g_omega dV/domega``. Last line ``wrong_sign_share: <value>``.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import torch
import yaml
from omegaconf import OmegaConf

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from torch_ctrl.experiments.ct import build_run, run_test_trial  # noqa: E402
from torch_ctrl.io import load_checkpoint  # noqa: E402
from torch_ctrl.systems.plant import wrap  # noqa: E402
from torch_ctrl.viz.plant import jacobian_u  # noqa: E402

NEAR_UP = 0.3     # rad


def _parse(text: str):
    """A command-line value: YAML, with numbers such as ``1e9`` read as numbers."""
    value = yaml.safe_load(text)
    try:
        return float(value) if isinstance(value, str) else value
    except ValueError:
        return value


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint", type=Path)
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                    help="config keys to change in the rebuilt run (a run from before a key: "
                         "env.over_rotation=1e9 rebuilds the cart-pole without the rule)")
    args = ap.parse_args()
    cfg = OmegaConf.load(args.checkpoint.parent / ".hydra" / "config.yaml")
    for item in args.set:
        key, value = item.split("=", 1)
        OmegaConf.update(cfg, key, _parse(value), force_add=True)
    cfg.trainer.compile = False
    trainer, _ = build_run(cfg)
    state = load_checkpoint(args.checkpoint)["state"]["trainer"]
    trainer.load_state_dict(state)
    h, k = trainer.history, trainer.reported
    print("| trials | ended by a failure | t_up of the 20 s trials | success |")
    print("| --- | --- | --- | --- |")
    for a in range(0, k, 10):
        b = min(a + 10, k)
        dur, t_up = h["duration"][:, a:b], h["t_up"][:, a:b]
        track = dur < cfg.env.trial_time - 1e-6
        full = t_up[~track].mean() if bool((~track).any()) else math.nan
        print(f"| {a + 1}-{b} | {track.double().mean():.2f} | {full:.2f} s | "
              f"{h['success'][:, a:b].nanmean():.2f} |")
    test = run_test_trial(trainer)
    x = torch.stack([s for s, _ in test.trajectory]).flatten(0, 1).double()
    u = torch.stack([a for _, a in test.trajectory]).flatten(0, 1)[:, 0].double()
    turns = torch.stack([s for s, _ in test.trajectory])[..., 2].double()
    turns = (turns - turns[:1]).abs().amax(0) / (2 * math.pi)            # (P,)
    print(f"test trials: {int((turns >= 2).sum())} of {trainer.P} learners spin the pole (two "
          f"turns or more; most turns {float(turns.max()):.1f})")
    theta = wrap(x[:, 2])
    near = theta.abs() < NEAR_UP
    g = jacobian_u(trainer.plant, x)                                  # (N, 4): d f / d u
    wrong = (g[:, 3] * u * theta > 0) & near
    value = trainer.learner.value
    P = trainer.P
    xs = x.view(-1, P, 4).transpose(0, 1).to(next(value.parameters())).requires_grad_(True)
    (grad,) = torch.autograd.grad(value(xs).sum(), xs)
    grad = grad.transpose(0, 1).flatten(0, 1).double()
    cart, pole = (g[:, 1] * grad[:, 1])[near], (g[:, 3] * grad[:, 3])[near]
    disagree = torch.sign(cart) != torch.sign(pole)
    print(f"test trials: {int(near.sum())} steps near upright (|theta| < {NEAR_UP}) of {len(x)}; "
          f"mean |u| there {u[near].abs().mean():.2f} N")
    print(f"cart term |g_v dV/dv| {cart.abs().mean():.3f}, pole term |g_omega dV/domega| "
          f"{pole.abs().mean():.3f}; they disagree at {disagree.double().mean():.2f} of these "
          f"steps, and the cart term wins at {(disagree & (cart.abs() > pole.abs())).double().mean():.2f}")
    print(f"wrong_sign_share: {wrong.sum() / max(int(near.sum()), 1):.2f}")


if __name__ == "__main__":
    main()
