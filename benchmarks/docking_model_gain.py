"""The learned model's gain df^/du against the design one over the states a docking run visits
(thesis 7.2 learns the lateral dynamics with eq. 3.35; issue 21).

    python benchmarks/docking_model_gain.py --row nrbf-eta10-1s --out /tmp/gain.png
    python benchmarks/docking_model_gain.py --row affine-thesis --population 1 --duration 2000 \\
        --extra trainer.compile=true --out /tmp/gain_affine_thesis.png

Runs one row of ``benchmarks/docking_table.py`` (its overrides and common settings; simulation
``i`` is the table's simulation ``i`` over the same time) and, after every plant step, evaluates
each learner's model gain ``d f^/du`` at ``u = 0`` (eq. 3.20's gain, ``LearnedModel.gain``) at the
state it holds, beside the design model's (``LateralErrorModel.f`` by autograd: ``(0, -0.25)`` in
the normalised errors, ``u`` in units of ``thrust_max``). Prints the fraction of visited states
where the learned rate gain has the design's sign and its median ratio to the design's, over the
run and its last 400 s, and draws the gain against time and over the visited states.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import add_docking_run_args  # noqa: E402
from docking_table import ROWS, SHORT, row_config  # noqa: E402
from torch_ctrl import experiments  # noqa: E402
from torch_ctrl.errors import DivergenceError  # noqa: E402
from torch_ctrl.experiments import docking  # noqa: E402
from torch_ctrl.systems.docking.lateral import LateralErrorModel  # noqa: E402

RATE_ROW = 1      # d(e_d)/dt: the only state derivative the thrust moves (the design's -0.25)


class GainRecord(NamedTuple):
    """What ``GainProbe`` saw: plant-step times ``t`` (T,), the learners' states ``x``
    (T, L, n), learned gains ``gain`` (T, L, n) (``d f^_k/du`` per state derivative ``k``) and
    the design gain ``design`` (n,)."""

    t: np.ndarray
    x: np.ndarray
    gain: np.ndarray
    design: np.ndarray


def design_gain(system: LateralErrorModel) -> torch.Tensor:
    """``d f/du`` (n,) of the design model at the origin, by autograd through ``f`` (the lateral
    error dynamics are linear: the same at every state)."""
    x = torch.zeros(2 * system.sim.population, system.state_dim, dtype=system.sim.dtype)
    u = torch.zeros(x.shape[0], 1, dtype=x.dtype, requires_grad=True)
    f = system.f(x, u)
    return torch.stack([torch.autograd.grad(f[0, k], u, retain_graph=True)[0][0, 0]
                        for k in range(system.state_dim)])


class GainProbe:
    """``post_step`` hook: at every plant step, each learner's held state and its model's gain
    there (``every``: keep one plant step in so many)."""

    def __init__(self, every: int = 1) -> None:
        self.every = every
        self.t: list[float] = []
        self.x: list[torch.Tensor] = []
        self.gain: list[torch.Tensor] = []

    def __call__(self, trainer, tr) -> None:
        step = tr.info
        if not step.plant_step or step.plant_tick % self.every:
            return
        x = trainer.env.x.detach()
        self.t.append(step.plant_tick * trainer.env.sim.p.plant_dt)
        self.x.append(x.cpu().clone())
        self.gain.append(trainer.model.gain(x)[..., 0].detach().cpu().clone())   # (L, n)

    def record(self, design: torch.Tensor) -> GainRecord:
        return GainRecord(np.asarray(self.t), torch.stack(self.x).double().numpy(),
                          torch.stack(self.gain).double().numpy(), design.double().numpy())


def probe_run(cfg, every: int = 1) -> tuple[GainRecord, dict]:
    """Validate and run ``cfg`` (a docking run with a learned model, as ``train.py`` runs it)
    with a ``GainProbe``; its record and the run's summary (``summary.json``'s dict; a
    non-finite plant ends the run as there: ``status`` diverged with its ``error``)."""
    experiments.validate(cfg)
    trainer, recorder, _, parts = docking.build_run(cfg)
    if trainer.model is None or not trainer.model.learns:
        raise ValueError("the row has no learned model (model=nrbf|affine|mlp)")
    probe = GainProbe(every)
    trainer.register("post_step", probe, name="gain_probe")
    error = None
    try:
        trainer.run()
    except DivergenceError as exc:
        error = str(exc)
    summary = docking.summarise(cfg, trainer, recorder, error, parts.pd_fit_error)
    rec = probe.record(design_gain(LateralErrorModel(parts.env.sim, parts.env.input_dim)))
    summary["model_lms_factor"] = lms_factor(trainer.model, rec, parts.params.controller_dt)
    return rec, summary


def lms_factor(model, rec: GainRecord, dt: float, samples: int = 200) -> dict[str, float]:
    """The model rule's per-sample factor on the rate output: how much of the error one update
    removes at the state it is taken at, ``dt eta_m |d f^_1/dw_m|^2`` for ``rule=lms`` (eq. 3.35
    integrated by Euler: it overshoots past 1 and diverges past 2), ``nlms_step`` for ``nlms``;
    at ``samples`` visited states (``u = 0``), median and largest over learners and states."""
    if model.rule == "nlms":
        return {"median": model.nlms_step, "max": model.nlms_step}
    picks = np.linspace(0, len(rec.t) - 1, min(samples, len(rec.t))).astype(int)
    ref = model.params[0]
    out = []
    for k in picks:
        x = torch.as_tensor(rec.x[k], dtype=ref.dtype, device=ref.device)
        with torch.enable_grad():
            f = model.predict(x, torch.zeros(x.shape[0], model.action_dim, dtype=x.dtype))
            grads = torch.autograd.grad(f[:, RATE_ROW].sum(), model.params)
        out.append(sum(g.flatten(1).pow(2).sum(1) for g in grads) * (dt * model.eta_m))
    factor = torch.stack(out).double().cpu().numpy()
    return {"median": float(np.median(factor)), "max": float(factor.max())}


def gain_statistics(rec: GainRecord, since: float = 0.0) -> dict[str, float] | None:
    """Over the samples at ``t > since``, all learners: the fraction where the learned rate
    gain has the design's sign, the median and 10/90 % quantiles of its ratio to the design's,
    and the largest |learned position gain| (the design's is 0); ``None`` without samples (a
    run stopped before ``since``)."""
    keep = rec.t > since
    if not keep.any():
        return None
    ratio = rec.gain[keep, :, RATE_ROW] / rec.design[RATE_ROW]
    return {"samples": int(ratio.size), "same_sign": float((ratio > 0).mean()),
            "median_ratio": float(np.median(ratio)),
            "ratio_q10": float(np.quantile(ratio, 0.1)),
            "ratio_q90": float(np.quantile(ratio, 0.9)),
            "max_abs_position_gain": float(np.abs(rec.gain[keep, :, 0]).max())}


def gain_figure(rec: GainRecord, title: str):
    """Left: the learned rate gain's ratio to the design's at the visited states against time
    (median and 10-90 % band over learners, every learner faint). Right: the visited states of
    every learner coloured by that ratio (1: the design gain), red crosses where it is <= 0
    (the policy then pushes the wrong way)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ratio = rec.gain[:, :, RATE_ROW] / rec.design[RATE_ROW]           # (T, L)
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.4), layout="constrained")
    ax[0].plot(rec.t, ratio, color="0.7", lw=0.4)
    ax[0].fill_between(rec.t, np.quantile(ratio, 0.1, 1), np.quantile(ratio, 0.9, 1),
                       color="C0", alpha=0.3, label="10-90 % of learners")
    ax[0].plot(rec.t, np.median(ratio, 1), color="C0", label="median")
    ax[0].axhline(1.0, color="k", ls="--", lw=1, label="design gain")
    ax[0].axhline(0.0, color="r", ls=":", lw=1)
    finite = ratio[np.isfinite(ratio)]
    low, high = np.quantile(finite, [0.01, 0.99]) if finite.size else (0.0, 1.0)
    ax[0].set(xlabel="time [s]", ylabel="learned / design  d(de/dt)/du",
              ylim=(min(-0.5, low), max(1.5, high)), title=title)
    if max(-low, high) > 10.0:                      # a diverging model: a log scale past +-1
        ax[0].set_yscale("symlog", linthresh=1.0)
    ax[0].legend(fontsize=8)
    x, r = rec.x.reshape(-1, rec.x.shape[-1]), ratio.reshape(-1)
    cs = ax[1].scatter(x[:, 0], x[:, 1], c=np.clip(r, 0.0, 2.0), s=2, cmap="viridis",
                       vmin=0.0, vmax=2.0)
    wrong = r <= 0
    ax[1].scatter(x[wrong, 0], x[wrong, 1], s=4, color="r", marker="x", lw=0.5,
                  label=f"wrong sign ({wrong.mean():.0%})")
    ax[1].legend(fontsize=8, loc="upper right")
    fig.colorbar(cs, ax=ax[1], label="learned / design gain (clipped to [0, 2])")
    ax[1].set(xlabel="e_rtrans / 0.3 m", ylabel="de_rtrans/dt / 0.03 m/s",
              xlim=(-1.05, 1.05), ylim=(-1.05, 1.05), title="visited states (all learners)")
    return fig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_docking_run_args(parser)
    parser.set_defaults(population=2, duration=2000.0)
    parser.add_argument("--row", required=True, choices=list(SHORT))
    parser.add_argument("--extra", nargs="*", default=[], help="overrides for the run")
    parser.add_argument("--every", type=int, default=1, help="probe one plant step in so many")
    parser.add_argument("--out", type=Path, required=True, help="the figure's path")
    args = parser.parse_args()
    torch.set_num_threads(1)
    name = SHORT[args.row]
    rec, summary = probe_run(row_config(ROWS[name], args), args.every)
    print(f"{name}: population {args.population}, seeds {args.seed}..."
          f"{args.seed + args.population - 1}, {args.duration:g} s; windows inside bounds "
          f"{summary['windows_inside_bounds']:.3f}, failures per simulation "
          f"{summary['failures_per_simulation']:.1f}, frozen learners "
          f"{len(summary['diverged'] or [])}; model rule's per-sample factor (past 2 it "
          f"diverges) {summary['model_lms_factor']}")
    for label, since in (("whole run", 0.0), ("last 400 s", args.duration - 400.0)):
        st = gain_statistics(rec, since)
        print(f"{label}: " + ("no samples" if st is None else
                              ", ".join(f"{k} {v:.3g}" for k, v in st.items())))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    gain_figure(rec, f"{name}").savefig(args.out, dpi=110)
    print(f"figure: {args.out}")


if __name__ == "__main__":
    main()
