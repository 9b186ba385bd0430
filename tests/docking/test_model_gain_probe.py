"""benchmarks/docking_model_gain.py (issue 21): the learned model's gain over the visited states
against the design gain; the table's per-row rates; benchmarks/docking_instability.py's
refusals (thesis 7.3, figure 7.12)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

import docking_instability as instability  # noqa: E402
import docking_model_gain as probe  # noqa: E402
import docking_table as table  # noqa: E402


def args(**kw) -> argparse.Namespace:
    base = dict(population=1, seed=0, duration=400.0, controller_dt=1.0, extra=[])
    return argparse.Namespace(**{**base, **kw})


def test_a_row_names_its_own_rate():
    """A row that names ``env.controller_dt`` runs at it whatever ``--controller-dt`` says; the
    thesis rows keep Euler (the table puts ``exact`` only where the row names no integrator)."""
    cfg = table.row_config(table.ROWS[table.SHORT["thesis-7.5"]], args(controller_dt=1.0))
    assert cfg.env.controller_dt == 0.02 and cfg.env.plant_dt == 1.0
    assert cfg.learner.integrator == "euler" and cfg.policy.squash == "atan"
    assert cfg.init.kind == "random" and cfg.policy.exploration.discretisation == "euler"
    cfg = table.row_config(table.ROWS[table.SHORT["affine-1s"]], args(controller_dt=0.02))
    assert cfg.env.controller_dt == 1.0 and cfg.learner.integrator == "exact"
    cfg = table.row_config(table.ROWS[table.SHORT["CT-RL-PD"]], args(controller_dt=0.5))
    assert cfg.env.controller_dt == 0.5


@pytest.mark.slow   # two 200 s runs: 46 s at a load of 6.5 on 2 cores
def test_a_model_that_does_not_learn_keeps_the_design_gain():
    """The probe's design gain is ``(0, -thrust_max / (m * rate_bound))`` = ``(0, -0.25)``
    (docs/docking.md). The affine model starts at it (``init.model_gain=design``); with ``eta_m
    = 0`` (plain LMS) it stays there, so the probe reads a ratio of exactly 1 at every visited
    state and a position gain of 0; a learning model moves off it."""
    short = args(duration=200.0, extra=["env.success_time=100"])
    frozen = table.ROWS[table.SHORT["affine-1s"]] + ("model.rule=lms", "model.eta_m=0")
    rec, summary = probe.probe_run(table.row_config(frozen, short))
    np.testing.assert_allclose(rec.design, [0.0, -150.0 / (20000.0 * 0.03)], atol=1e-15)
    assert rec.gain.shape == (200, 2, 2) and rec.x.shape == (200, 2, 2)
    st = probe.gain_statistics(rec)
    assert st["same_sign"] == 1.0 and st["median_ratio"] == pytest.approx(1.0, abs=1e-12)
    assert st["ratio_q10"] == pytest.approx(1.0, abs=1e-12)
    assert st["max_abs_position_gain"] < 1e-12
    assert summary["status"] == "ok"
    assert summary["model_lms_factor"] == {"median": 0.0, "max": 0.0}     # eta_m = 0
    rec, _ = probe.probe_run(table.row_config(table.ROWS[table.SHORT["affine-1s"]], short))
    st = probe.gain_statistics(rec)
    assert st["ratio_q90"] - st["ratio_q10"] > 0.01


def test_gain_statistics_by_hand():
    """Ratios 2, -1 (wrong sign), 1, 0.5 against a design gain of -0.25."""
    t = np.array([1.0, 2.0])
    gain = np.array([[[0.0, -0.5], [0.0, 0.25]], [[0.1, -0.25], [0.0, -0.125]]])
    rec = probe.GainRecord(t, np.zeros_like(gain), gain, np.array([0.0, -0.25]))
    st = probe.gain_statistics(rec)
    assert st["samples"] == 4 and st["same_sign"] == 0.75
    assert st["median_ratio"] == pytest.approx(0.75)
    assert st["max_abs_position_gain"] == pytest.approx(0.1)
    assert probe.gain_statistics(rec, since=1.5)["samples"] == 2
    assert probe.gain_statistics(rec, since=2.0) is None
    assert probe.gain_figure(rec, "test") is not None


def test_euler_at_kappa_or_slower_is_refused_and_the_cases_are_not():
    """Euler TD at ``controller_dt >= kappa = 0.1 s`` is refused (``1 - dt/kappa <= 0``); the
    thesis's rates, a 0.05 s controller and everything at 0.02 s are accepted."""
    a = args(duration=2000.0)
    for overrides in instability.REFUSED.values():
        assert "1 - dt/kappa <= 0" in instability.refusal(overrides, a)
    for overrides in instability.CASES.values():
        assert instability.refusal(overrides, a) == "accepted"


def test_row_line_of_a_run_stopped_before_its_first_window():
    """A run stopped at its first divergence (148 s of 400) has no window and no last 400 s:
    the row says so instead of 0.000, and names the frozen learner and the stop."""
    none = {k: [None, None] for k in ("rms_e_p2p", "max_e_p2p", "fuel_per_400s")}
    s = {"last_400s_per_simulation": none, "windows_inside_bounds": 0.0,
         "windows_inside_bounds_last_2000s": 0.0, "windows_done": 0,
         "failures_per_simulation": 5.0, "last_400s_reward_7_5_per_s": None,
         "diverged": [{"time": 147.0}], "learners": 4, "simulated_s": 148.0,
         "duration_s": 10000.0, "bench_wall_s": 25.0}
    line = table.row_line("r", s)
    assert line.startswith("| r | none finished | - | 5.0 | nan ± nan |")
    assert "1/4 (first at 147 s; run stopped at 148 s)" in line
    s.update(windows_done=25, windows_inside_bounds=0.96, diverged=[],
             last_400s_per_simulation={k: [0.001, 0.003] for k in none})
    assert table.row_line("r", s).startswith("| r | 0.960 | 0.000 | 5.0 | 2.00 ± 1.00 | 2.0 |")


def test_navigated_rate_noise_grows_as_one_over_the_sensor_period():
    """The alpha-beta filter's rate from white position noise: sigma_v = k sigma / T with
    k^2 = 2 beta^2 / (alpha (4 - 2 alpha - beta)) (the filter's steady-state variance), so
    about 0.88 mm/s at 1 s and 50 times that at 0.02 s, past the 30 mm/s bound."""
    from torch_ctrl.experiments._docking_config import from_config
    p = from_config(table.row_config(instability.BASE, args()).env)
    slow, fast = (instability.rate_noise(p, t, samples=4000) for t in (1.0, 0.02))
    assert fast / slow == pytest.approx(50.0, rel=1e-9)
    k = (2 * 0.15 ** 2 / (0.5 * (4 - 1.0 - 0.15))) ** 0.5
    assert slow == pytest.approx(k * 0.005, rel=0.05)
    assert fast > p.rate_bound
