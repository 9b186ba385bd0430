"""Docking controllers on the same seeds and disturbances (thesis 7.1-7.3, issue 9).

    python benchmarks/docking_table.py                        # 8 seeds, 10,000 s, every row
    python benchmarks/docking_table.py --population 2 --duration 2000 --rows PD CT-RL-PD
    python benchmarks/docking_table.py --controller-dt 0.02   # the thesis's rates (slow)
    python benchmarks/docking_table.py --rows thesis-7.4 thesis-7.5 thesis-7.6 \
        --extra trainer.compile=true --json out.json          # the thesis's own configuration
    python benchmarks/docking_table.py --rows nrbf-eta10-1s affine-1s --gain-figures docs/figures
    python benchmarks/docking_table.py --rows PD LQG FVI FVI-error     # fitted value iteration

Rows run eagerly unless ``--extra trainer.compile=true``; the rows at the thesis's rates
(``*-thesis``, ``thesis-*``: 500,000 controller steps each) took 9-23 minutes each compiled on
a shared 2-core machine, so "every row" is hours.

Every row runs ``train.py``'s docking task through the one trainer, float64, seeds
``seed..seed+P-1`` (the same disturbance phases and sensor noise in every row). Rates: uniform
``--controller-dt`` (default 1 s: controller, sensor and plant together; the CT-RL rows then use
``learner.integrator=exact`` unless the row names its integrator: Euler is unstable at ``dt >=
kappa``; and, at ``dt >= 2 tau_n`` where the thesis's Euler filter is unstable, the exact
unit-variance noise filter ``policy.exploration.discretisation=unit``, unless the row names its
filter). A row that names its own ``env.controller_dt`` (the learned-model rows, the thesis's
configuration ``THESIS``: controller 0.02 s, plant and sensor 1 s) runs at that rate whatever
``--controller-dt`` says. Prints a markdown table
(mean over seeds, ± the standard deviation where it helps) and, last, the ratio of the PD-shaped
CT-RL's RMS ``e_p2p`` to PD's: ``ctrl_pd_vs_pd_rms_ratio: value``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import add_docking_run_args  # noqa: E402
from tests.conftest import make_cfg  # noqa: E402
from train import train  # noqa: E402

CT = ("experiment=docking_ctrl",)
TAU_N = 0.5   # the exploration filter's time constant of every row (conf/policy/value_gradient.yaml)
SLOW = ("policy.c=1.35", "learner.tau_v=30", "learner.eta_v=0.1")   # the bound-holding setting
DECAY = ("policy.exploration.schedule=time_decay",)                 # sigma to 0 at the end
EXPLORE = ("policy.exploration.v0=5", "policy.exploration.v1=10")   # sigma_0 wherever V < 5
FIT_MLP4 = ("init.grid_points=5", "init.iterations=100")             # a 4-D MLP's PD start
MLP4 = ("controller.input=4", "approximator=mlp", "approximator.hidden=[32,32]", *FIT_MLP4)
UNIFORM = ("env.controller_dt=1.0",)                                 # everything at 1 s
THESIS_RATES = ("env.controller_dt=0.02",)                # plant and sensor stay 1 s
# The thesis's own docking setting (7.2-7.3): random start, arctan squash, Euler TD and Euler
# exploration filter, controller 0.02 s against plant and sensor 1 s.
THESIS_SETTING = ("init=random", "policy.squash=atan", "learner.integrator=euler",
                  "policy.exploration.discretisation=euler")
THESIS = CT + THESIS_RATES + THESIS_SETTING
THESIS_MODEL = ("model=nrbf",)   # the thesis's own 15x15x2 NRBF, eta_m 500 (docs/docking.md)
REWARDS = {"7.4": "linear", "7.5": "saddle", "7.6": "sqrt"}
FVI = ("experiment=docking_fvi",)   # planned offline on the known lateral model (issue 31)
FVI_ERROR = FVI + ("learner.state_weight=error",)   # its reward -42 e^2: LQG's frontier Q
# A row whose every learner diverges ends at the first divergence: with all learners frozen the
# trainer's trial reports never end (CTTrainer._report, issue 21's report).
STOP = "learner.on_divergence=stop"
ROWS = {
    "PD": ("experiment=docking_pd",),
    "LQG": ("experiment=docking_lqg",),
    "neuro-fuzzy": ("experiment=docking_neurofuzzy",),
    "CT-RL random init (thesis 7.2)": CT + ("init=random", "policy.squash=atan"),
    "CT-RL zero init": CT + ("init=zero",),
    "CT-RL PD init": CT,
    "CT-RL PD init, reward 7.4": CT + ("env.reward=linear",),
    "CT-RL PD init, reward 7.6": CT + ("env.reward=sqrt",),
    "CT-RL PD init, c 1.35, tau_v 30, eta_v 0.1": CT + SLOW,
    "CT-RL per-axis, NRBF 9x9 (slow setting)": CT + SLOW + ("approximator.counts=[9,9]",),
    "CT-RL MIMO, NRBF 9^4 (slow setting)": ("experiment=docking_mimo",),
    "CT-RL per-axis 4-D input, MLP 32x32 (slow setting)": CT + SLOW + MLP4,
    "CT-RL MIMO, MLP 32x32 (slow setting)": ("experiment=docking_mimo", "approximator=mlp",
                                             "approximator.hidden=[32,32]", *FIT_MLP4),
    "CT-RL slow setting, kappa 1.25, exact": CT + SLOW + ("learner.kappa=1.25",
                                                          "learner.integrator=exact"),
    "CT-RL slow setting, kappa 1.25, Euler": CT + SLOW + ("learner.kappa=1.25",
                                                          "learner.integrator=euler"),
    "CT-RL slow setting, exploration on": CT + SLOW + EXPLORE,
    "CT-RL slow setting, exploration on, decaying over the run": CT + SLOW + EXPLORE + DECAY,
    "CT-RL PD init, exploration decaying over the run": CT + DECAY,
    "CT-RL PD init, NRBF model (eta_m 500), 1 s": CT + UNIFORM + ("model=nrbf", STOP),
    "CT-RL PD init, NRBF model (eta_m 10), 1 s": CT + UNIFORM + ("model=nrbf", "model.eta_m=10"),
    "CT-RL PD init, NRBF model (eta_m 500), thesis rates": CT + THESIS_RATES + ("model=nrbf",),
    "CT-RL PD init, affine model, 1 s": CT + UNIFORM + ("model=affine",),
    "CT-RL PD init, affine model, thesis rates": CT + THESIS_RATES + ("model=affine",),
    "FVI planned, goal-peaked value, reward 7.5, c 1.35": FVI,
    "FVI planned, goal-peaked value, error weight, c 1.35": FVI_ERROR,
    **{f"thesis configuration, known model, reward {r}": THESIS + (f"env.reward={name}",)
       for r, name in REWARDS.items()},
    **{f"thesis configuration, learned model, reward {r}": THESIS + THESIS_MODEL
       + (f"env.reward={name}",) for r, name in REWARDS.items()},
}
SHORT = {"PD": "PD", "LQG": "LQG", "NF": "neuro-fuzzy", "CT-RL-random":
         "CT-RL random init (thesis 7.2)", "CT-RL-zero": "CT-RL zero init",
         "CT-RL-PD": "CT-RL PD init", "CT-RL-PD-7.4": "CT-RL PD init, reward 7.4",
         "CT-RL-PD-7.6": "CT-RL PD init, reward 7.6",
         "CT-RL-PD-slow": "CT-RL PD init, c 1.35, tau_v 30, eta_v 0.1",
         "CT-RL-9x9": "CT-RL per-axis, NRBF 9x9 (slow setting)",
         "CT-RL-MIMO": "CT-RL MIMO, NRBF 9^4 (slow setting)",
         "CT-RL-MLP4": "CT-RL per-axis 4-D input, MLP 32x32 (slow setting)",
         "CT-RL-MIMO-MLP": "CT-RL MIMO, MLP 32x32 (slow setting)",
         "CT-RL-k1.25-exact": "CT-RL slow setting, kappa 1.25, exact",
         "CT-RL-k1.25-euler": "CT-RL slow setting, kappa 1.25, Euler",
         "CT-RL-slow-explore": "CT-RL slow setting, exploration on",
         "CT-RL-slow-decay": "CT-RL slow setting, exploration on, decaying over the run",
         "CT-RL-PD-decay": "CT-RL PD init, exploration decaying over the run",
         "nrbf-1s": "CT-RL PD init, NRBF model (eta_m 500), 1 s",
         "nrbf-eta10-1s": "CT-RL PD init, NRBF model (eta_m 10), 1 s",
         "nrbf-thesis": "CT-RL PD init, NRBF model (eta_m 500), thesis rates",
         "affine-1s": "CT-RL PD init, affine model, 1 s",
         "affine-thesis": "CT-RL PD init, affine model, thesis rates",
         "FVI": "FVI planned, goal-peaked value, reward 7.5, c 1.35",
         "FVI-error": "FVI planned, goal-peaked value, error weight, c 1.35",
         **{f"thesis-{r}": f"thesis configuration, known model, reward {r}" for r in REWARDS},
         **{f"thesis-model-{r}": f"thesis configuration, learned model, reward {r}"
            for r in REWARDS}}


def row_controller_dt(overrides: tuple[str, ...], default: float) -> float:
    """The controller step a row runs at: its own ``env.controller_dt``, else ``default``."""
    named = [o.split("=", 1)[1] for o in overrides if o.startswith("env.controller_dt=")]
    return float(named[-1]) if named else default


def row_config(overrides: tuple[str, ...], args: argparse.Namespace):
    """The composed config of a row: ``overrides`` on the common seeds, length and rates."""
    dt = row_controller_dt(overrides, args.controller_dt)
    common = [f"population={args.population}", f"seed={args.seed}", "dtype=float64",
              f"env.duration={args.duration}", f"env.controller_dt={dt}",
              "logger.tensorboard=false", "logger.figures=false", "logger.progress_every=0",
              "logger.checkpoint_every=0", *args.extra]
    if "experiment=docking_ctrl" in overrides and dt >= 0.1 and not any(
            o.startswith("learner.integrator=") for o in (*overrides, *args.extra)):
        common.append("learner.integrator=exact")
    if "experiment=docking_ctrl" in overrides and dt >= 2 * TAU_N and not any(
            o.startswith("policy.exploration.discretisation=") for o in (*overrides, *args.extra)):
        common.append("policy.exploration.discretisation=unit")   # Euler's filter: dt < 2 tau_n
    if "experiment=docking_neurofuzzy" in overrides:
        common.append(f"policy.explore_until={max(args.duration - 400.0, 1.0)}")
    return make_cfg(*overrides, *common)


def learns_model(overrides: tuple[str, ...]) -> bool:
    """Whether a row learns its model (``model=nrbf|affine|mlp``)."""
    return any(o.startswith("model=") and o != "model=known" for o in overrides)


def run_row(overrides: tuple[str, ...], args: argparse.Namespace, short: str = "row") -> dict:
    """One row: a docking run of ``overrides`` on the common seeds; its summary. With
    ``args.gain_figures``, a learned-model row runs with ``docking_model_gain``'s probe (the
    same run) and draws its gain there as ``docking_model_gain_<short>.png``; the summary gains
    ``model_gain``: the probe's statistics over the run and its last 400 s."""
    cfg = row_config(overrides, args)
    start = time.perf_counter()
    figures = getattr(args, "gain_figures", None)
    if figures is not None and learns_model(overrides):
        import docking_model_gain as gain
        rec, summary = gain.probe_run(cfg)
        summary["model_gain"] = {"run": gain.gain_statistics(rec),
                                 "last_400s": gain.gain_statistics(rec, args.duration - 400.0)}
        figures.mkdir(parents=True, exist_ok=True)
        gain.gain_figure(rec, short).savefig(figures / f"docking_model_gain_{short}.png", dpi=110)
    else:
        with tempfile.TemporaryDirectory() as run_dir:
            summary = train(cfg, run_dir)
    summary["bench_wall_s"] = time.perf_counter() - start
    return summary


def row_line(name: str, s: dict) -> str:
    """The markdown row of summary ``s``: means over seeds (± their standard deviation) of the
    last 400 s; ``none finished`` where a run stopped before its first window ended."""
    last = s["last_400s_per_simulation"]
    rms = np.asarray(last["rms_e_p2p"], dtype=float) * 1e3        # None (not reached): nan
    mx = np.asarray(last["max_e_p2p"], dtype=float) * 1e3
    fuel = np.asarray(last["fuel_per_400s"], dtype=float)
    windows = (f"{s['windows_inside_bounds']:.3f} | {s['windows_inside_bounds_last_2000s']:.3f}"
               if s["windows_done"] else "none finished | -")
    return (f"| {name} | {windows} | {s['failures_per_simulation']:.1f} "
            f"| {rms.mean():.2f} ± {rms.std():.2f} | {mx.mean():.1f} "
            f"| {fuel.mean():.0f} ± {fuel.std():.0f} "
            f"| {nan_if_none(s['last_400s_reward_7_5_per_s']):.4f} | {frozen(s)} "
            f"| {s['bench_wall_s']:.0f} |")


def nan_if_none(value: float | None) -> float:
    """``value``, or NaN for a metric the run did not reach."""
    return float("nan") if value is None else value


def frozen(summary: dict) -> str:
    """``k/n (first at t s)``: how many of the run's learners diverged and were frozen, and when
    the first did; ``0`` when none."""
    events = summary.get("diverged") or []
    if not events:
        return "0"
    first = min(float(e["time"]) for e in events)
    stopped = (f"; run stopped at {summary['simulated_s']:.0f} s"
               if summary["simulated_s"] < summary["duration_s"] else "")
    return f"{len(events)}/{summary['learners']} (first at {first:.0f} s{stopped})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_docking_run_args(parser)
    parser.add_argument("--rows", nargs="*", default=list(SHORT), choices=list(SHORT))
    parser.add_argument("--extra", nargs="*", default=[], help="overrides for every row")
    parser.add_argument("--json", type=Path, help="write each row's summary here")
    parser.add_argument("--gain-figures", type=Path, help="learned-model rows: their model "
                        "gain against the design's, a figure per row in this folder")
    args = parser.parse_args()
    torch.set_num_threads(1)
    results = {}
    for short in args.rows:
        name = SHORT[short]
        results[name] = s = run_row(ROWS[name], args, short)
        print(f"# {name}: {s['bench_wall_s']:.0f} s", file=sys.stderr, flush=True)
        if args.json is not None:
            args.json.write_text(json.dumps(results, indent=1, default=str))
    print(f"Seeds {args.seed}..{args.seed + args.population - 1}, {args.duration:.0f} s, "
          f"controller dt {args.controller_dt:g} s unless the row names its rate, float64; "
          "e_p2p columns: the true port-to-port error of the last 400 s, both lateral axes; "
          "reward 7.5 per second of the last 400 s, both axes summed; frozen: learners whose "
          "weights went non-finite (they fly the lateral PD law from then on).\n")
    print("| controller | windows inside bounds | last 2,000 s | trial failures per seed "
          "| RMS e_p2p (mm) | max e_p2p (mm) | fuel per 400 s (N s) | reward 7.5 per s "
          "| frozen | wall (s) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, s in results.items():
        print(row_line(name, s))
    for name, s in results.items():
        if "model_gain" in s:
            print(f"\nmodel gain, {name} (its rule's per-sample factor, past 2 it diverges: "
                  f"median {s['model_lms_factor']['median']:.3g}, largest "
                  f"{s['model_lms_factor']['max']:.3g}): " + "; ".join(
                f"{span}: same sign as the design {g['same_sign']:.3f}, learned/design median "
                f"{g['median_ratio']:.3g} (10-90 %: {g['ratio_q10']:.3g} to {g['ratio_q90']:.3g})"
                for span, g in s["model_gain"].items() if g is not None))
    if "PD" in results and "CT-RL PD init" in results:
        ratio = (results["CT-RL PD init"]["last_400s"]["rms_e_p2p"]
                 / results["PD"]["last_400s"]["rms_e_p2p"])
        print(f"\nctrl_pd_vs_pd_rms_ratio: {ratio:.4f}")


if __name__ == "__main__":
    main()
