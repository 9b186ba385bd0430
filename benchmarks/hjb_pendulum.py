"""The pendulum's discounted value on a fine grid by ``classic.hjb_grid`` (a reference value).

    python benchmarks/hjb_pendulum.py                          # 512 x 513 nodes, h = 0.05 s
    python benchmarks/hjb_pendulum.py --points 256 257 --omega-max 7 --out /tmp/wide.pt

The problem of the value learners with the plant's defaults: ``x_dot = f(x, u)`` of
``Pendulum()``, reward rate ``cos(theta) - h(u)`` with the atan action cost (``c = 0.1``),
``tau_v = 1`` s, the box ``[-pi, pi) x [-omega_max, omega_max]`` with ``omega`` clamped to it.
The clamp changes the problem, not only its border: the swing-up passes ``|omega| ~ 6`` rad/s,
so at the plant's ``omega_max = 3.5`` the value is a speed-capped pendulum's; from
``--omega-max 7`` on it is the unbounded problem's. Prints the solve time, iterations, the
residual, the value range and the value at the bottom and the top; saves the solution (axes,
values, greedy policy, the problem's parameters) to ``--out`` (``torch.load``).
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import torch

from torch_ctrl.classic import hjb_grid
from torch_ctrl.ct.action_cost import action_cost
from torch_ctrl.systems.pendulum import Pendulum

ROOT = Path(__file__).resolve().parents[1]
C, SQUASH, TAU_V = 0.1, "atan", 1.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, nargs=2, default=(512, 513), metavar=("N_THETA",
                                                                               "N_OMEGA"))
    ap.add_argument("--step", type=float, default=0.05, help="the scheme's step h, s")
    ap.add_argument("--omega-max", type=float, default=Pendulum().omega_max,
                    help="the grid's omega range, rad/s (default: the plant's)")
    ap.add_argument("--actions", type=int, default=21)
    ap.add_argument("--refine", type=int, default=5)
    ap.add_argument("--threads", type=int, default=torch.get_num_threads())
    ap.add_argument("--out", type=Path, default=ROOT / "outputs" / "hjb_pendulum.pt")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    plant = Pendulum()
    low, high = [-math.pi, -args.omega_max], [math.pi, args.omega_max]

    def rho(x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        return plant.reward(x, u) - action_cost(u, plant.u_max, C, SQUASH)

    start = time.perf_counter()
    g = hjb_grid.solve(plant.f, rho, low, high, plant.periodic, plant.u_max, TAU_V,
                       step=args.step, points=args.points, actions=args.actions,
                       refine=args.refine)
    wall = time.perf_counter() - start
    bottom, top = g(torch.tensor([[math.pi, 0.0], [0.0, 0.0]], dtype=torch.float64)).tolist()
    print(f"points {args.points[0]} x {args.points[1]}, step {args.step} s, omega_max "
          f"{args.omega_max}, actions {args.actions}, refine {args.refine}, "
          f"{args.threads} threads")
    print(f"solve {wall:.2f} s, {g.iterations} iterations, residual {g.residual:.2e}")
    print(f"value min {float(g.values.min()):.6f} max {float(g.values.max()):.6f}; "
          f"V(pi, 0) {bottom:.6f}, V(0, 0) {top:.6f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"axes": g.axes, "values": g.values, "policy": g.policy, "periodic": g.periodic,
                "iterations": g.iterations, "residual": g.residual, "low": low, "high": high,
                "u_max": plant.u_max, "tau_v": TAU_V, "step": args.step, "c": C,
                "squash": SQUASH}, args.out)
    print(f"saved {args.out}")


if __name__ == "__main__":
    main()
