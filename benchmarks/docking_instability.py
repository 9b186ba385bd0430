"""Thesis figure 7.12: is the docking learner unstable when the rates change (thesis 7.3)?

    python benchmarks/docking_instability.py --out docs/figures/docking_instability.png
    python benchmarks/docking_instability.py --noise-only   # the refusals and the rate noise

Thesis 7.3: with the controller at 0.02 s and plant and sensor at 1 s the learner runs; "trying
to change the sample rate of the controller appears to lead to instability in the Euler
integration", and running the rest of the system at the controller's rate "leads to an unstable
algorithm for unknown reasons, even when the measurement noise is neglected" (figure 7.12).
Each case is the thesis's own configuration (``docking_table.THESIS_SETTING``: random start,
arctan squash, Euler TD and Euler exploration filter, known model, reward 7.5) at other rates,
on the same seeds. First the cases validation refuses (Euler at ``controller_dt >= kappa``:
the trace factor ``1 - dt/kappa`` is not positive), with the refusal, and the navigated rate's
noise from the sensor noise alone at a 1 s and a 0.02 s sensor; then one run per case,
recording after every plant step the true ``e_p2p`` (y) of simulation 0 and each learner's
largest value weight ``max |w_v|``. Prints each case's windows inside the bounds, failures,
trials, last-400 s RMS ``e_p2p`` and the growth of ``max |w_v|``; draws the three against time.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import add_docking_run_args  # noqa: E402
from docking_table import CT, THESIS_SETTING, row_config  # noqa: E402
from torch_ctrl.errors import ConfigError  # noqa: E402
from torch_ctrl.experiments import docking  # noqa: E402
from torch_ctrl.experiments._docking_config import from_config  # noqa: E402
from torch_ctrl.systems.docking.navigation import AlphaBetaNavigation  # noqa: E402
from torch_ctrl.systems.docking.params import DockingParams  # noqa: E402

BASE = CT + THESIS_SETTING
FAST_PLANT = ("env.plant_dt=0.02", "env.sensor_period=0.02")
NO_NOISE = ("env.sensor.position_noise=0.0", "env.sensor.angle_noise=0.0")
CASES = {
    "thesis rates: controller 0.02 s, plant and sensor 1 s": ("env.controller_dt=0.02",),
    "controller 0.05 s (Euler trace factor 0.5), plant and sensor 1 s":
        ("env.controller_dt=0.05",),
    "everything at 0.02 s": ("env.controller_dt=0.02", *FAST_PLANT),
    "everything at 0.02 s, no sensor noise": ("env.controller_dt=0.02", *FAST_PLANT, *NO_NOISE),
}
REFUSED = {
    "controller 0.1 s (= kappa)": ("env.controller_dt=0.1",),
    "controller 1 s, everything at 1 s": ("env.controller_dt=1.0",),
}


class WeightProbe:
    """``post_step`` hook: at every plant step, the true ``e_p2p`` of simulation 0's y axis and
    every learner's largest absolute value weight."""

    def __init__(self) -> None:
        self.t: list[float] = []
        self.e: list[float] = []
        self.w: list[torch.Tensor] = []

    def __call__(self, trainer, tr) -> None:
        step = tr.info
        if not step.plant_step:
            return
        self.t.append(step.plant_tick * trainer.env.sim.p.plant_dt)
        self.e.append(float(step.errors["e_real"][0, 0]))
        self.w.append(torch.stack([p.detach().abs().flatten(1).amax(1)
                                   for p in trainer.learner.params]).amax(0).cpu())

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Times (T,), e_p2p (T,) and max |w_v| (T, learners)."""
        return np.asarray(self.t), np.asarray(self.e), torch.stack(self.w).double().numpy()


def rate_noise(p: DockingParams, sensor_period: float, samples: int = 20000,
               seed: int = 0) -> float:
    """The navigated lateral rate's standard deviation (m/s) from the sensor noise alone: the
    simulator's alpha-beta filter (``AlphaBetaNavigation``, thesis 6.2.1) fed ``samples`` white
    measurements of a port at rest, ``position_noise`` 1-sigma, at ``sensor_period`` (its first
    tenth left out as the filter's transient). The bound on the rate is ``p.rate_bound``."""
    q = replace(p, sensor_period=sensor_period)
    nav = AlphaBetaNavigation(q, torch.zeros(6, 6, dtype=torch.float64),
                              torch.zeros(1, 6, dtype=torch.float64))
    g = torch.Generator().manual_seed(seed)
    rates = []
    for _ in range(samples):
        nav.update(p.position_noise * torch.randn(1, 6, generator=g, dtype=torch.float64),
                   torch.zeros(1, 6, dtype=torch.float64))
        rates.append(float(nav.z_d[0, 1]))
    return float(np.std(rates[samples // 10:]))


def refusal(overrides: tuple[str, ...], args: argparse.Namespace) -> str:
    """Validation's message for a case it refuses, or ``accepted``."""
    try:
        docking.validate(row_config(BASE + overrides, args))
    except ConfigError as exc:
        return str(exc)
    return "accepted"


def run_case(overrides: tuple[str, ...], args: argparse.Namespace) -> tuple[dict, tuple]:
    """One case's summary and its probe's arrays."""
    cfg = row_config(BASE + overrides, args)
    docking.validate(cfg)
    trainer, recorder, _, _ = docking.build_run(cfg)
    probe = WeightProbe()
    trainer.register("post_step", probe, name="weight_probe")
    trainer.run()
    return docking.summarise(cfg, trainer, recorder), probe.arrays()


def figure(results: dict[str, tuple[dict, tuple]], bound: float):
    """Per case (one column): |e_p2p| (y, simulation 0) with the bound, every learner's
    max |w_v| (log scale) and the trial durations against their end time."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(3, len(results), figsize=(4.2 * len(results), 8.5), sharex=True,
                           layout="constrained", squeeze=False)
    for k, (name, (summary, (t, e, w))) in enumerate(results.items()):
        ax[0, k].plot(t, np.abs(e) * 1e3, lw=0.5)
        ax[0, k].axhline(bound * 1e3, color="r", ls="--", lw=1)
        ax[0, k].set(title=name, ylabel="|e_p2p| y, simulation 0 [mm]" if k == 0 else None)
        ax[1, k].semilogy(t, w, lw=0.6)
        ax[1, k].set(ylabel="max |w_v| per learner" if k == 0 else None)
        for d in summary["trial_durations"]:
            ends = np.cumsum(d)
            ax[2, k].plot(ends, d, ".-", ms=3, lw=0.5)
        ax[2, k].set(xlabel="time [s]", ylabel="trial duration [s]" if k == 0 else None)
    for a in ax[0]:
        a.title.set_fontsize(9)
    return fig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_docking_run_args(parser)
    parser.set_defaults(population=2, duration=2000.0)
    parser.add_argument("--cases", nargs="*", type=int, default=list(range(len(CASES))),
                        help="indices into CASES")
    parser.add_argument("--extra", nargs="*", default=[], help="overrides for every case")
    parser.add_argument("--out", type=Path, help="the figure's path (required with cases)")
    parser.add_argument("--noise-only", action="store_true",
                        help="print the refusals and the navigated rate's noise, run nothing")
    args = parser.parse_args()
    torch.set_num_threads(1)
    for name, overrides in REFUSED.items():
        print(f"{name}: {refusal(overrides, args)}")
    p = from_config(row_config(BASE, args).env)
    for period in (1.0, 0.02):
        print(f"navigated rate noise from the sensor noise alone, sensor period {period:g} s: "
              f"{1e3 * rate_noise(p, period):.2f} mm/s (1 sigma; the bound: "
              f"{1e3 * p.rate_bound:g} mm/s)", flush=True)
    if args.noise_only:
        return
    if args.out is None:
        parser.error("--out is required unless --noise-only")
    results = {}
    for i in args.cases:
        name = list(CASES)[i]
        results[name] = summary, (t, _, w) = run_case(CASES[name], args)
        rms = summary["last_400s"]["rms_e_p2p"]
        print(f"{name}: windows inside bounds {summary['windows_inside_bounds']:.3f}, failures "
              f"per simulation {summary['failures_per_simulation']:.1f}, trials "
              f"{summary['trials']}, last-400 s RMS e_p2p "
              f"{'-' if rms is None else f'{1e3 * rms:.1f} mm'}, max |w_v| "
              f"{w[0].max():.3g} at {t[0]:g} s -> {w[-1].max():.3g} at {t[-1]:g} s, frozen "
              f"{len(summary['diverged'] or [])}, {summary['wall_s']:.0f} s", flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    figure(results, 0.3).savefig(args.out, dpi=100)
    print(f"figure: {args.out}")


if __name__ == "__main__":
    main()
