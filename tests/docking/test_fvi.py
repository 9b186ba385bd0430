"""``experiment=docking_fvi``: fitted value iteration plans the lateral values on the known
lateral model, the docking flies them (issue 31; docs/docking_beyond.md)."""

from __future__ import annotations

import json

import pytest
import torch

from tests.conftest import make_cfg
from torch_ctrl import experiments
from torch_ctrl.errors import ConfigError
from torch_ctrl.experiments import _docking_build, _docking_fvi

TINY = ("experiment=docking_fvi", "population=1", "env.duration=400", "learner.iterations=2",
        "learner.samples=64", "learner.horizon=4", "learner.epochs=1", "learner.batch=32",
        "approximator.hidden=[8]", "learner.test_every=1", "logger=none",
        "logger.progress_every=1")


def test_a_tiny_plan_flies_a_short_docking_and_writes_its_summary(tmp_path, capsys):
    from train import train
    cfg = make_cfg(*TINY)
    assert experiments.validate(cfg).__name__ == "torch_ctrl.experiments.docking"
    summary = train(cfg, tmp_path)
    out = capsys.readouterr().out
    assert "planning    2/2" in out and "planned by fitted value iteration" in out
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["status"] == "ok" and saved["learner"] == "fvi"
    assert saved["windows_done"] == 1 and saved["last_400s"]["rms_e_p2p"] is not None
    assert saved["objective"] == pytest.approx(summary["last_400s"]["rms_e_p2p"])
    fvi = saved["fvi"]
    assert fvi["iterations_run"] == 2 and len(fvi["k_p"]) == len(fvi["k_d"]) == 2
    assert fvi["gain_per_iteration"]["iteration"] == [1, 2]
    assert fvi["fixed_point"]["stable"] and len(fvi["fixed_point"]["k_p"]) == 2


def test_the_docking_flies_the_planned_value_without_learning():
    cfg = make_cfg(*TINY)
    from torch_ctrl.experiments.docking import build_run, plan
    trainer, _, _, parts = build_run(cfg)
    assert trainer.learner.value is parts.planner.value and not trainer.learn
    assert trainer.noise is None
    plan(parts, trainer)
    before = [t.clone() for t in trainer.learner.value.parameters()]
    trainer.run()
    assert all(torch.equal(a, b) for a, b in zip(before, trainer.learner.value.parameters()))


@pytest.mark.parametrize("override, key", [
    ("learner.plan_dt=2.0", "learner.plan_dt"),          # above env.controller_dt
    ("learner.plan_dt=0", "learner.plan_dt"),
    ("learner.state_weight=rms", "learner.state_weight"),
    ("learner.lam=1.5", "learner.lam"),
    ("learner.samples=0", "learner.samples"),
    ("learner.failures=forget", "learner.failures"),
    ("learner.kind=td", "learner.kind"),
    ("model=affine", "model.kind"),
    ("init=pd", "init.kind"),
    ("controller=mimo", "controller.kind"),
    ("+policy.exploration.enabled=true", "policy.exploration"),
    ("approximator=nrbf_som", "approximator._target_"),
])
def test_a_bad_fvi_key_is_refused_naming_it(override, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        experiments.validate(make_cfg("experiment=docking_fvi", override))


def _fixed_point(*overrides: str) -> tuple[dict, object]:
    cfg = make_cfg("experiment=docking_fvi", "population=1", *overrides)
    parts = _docking_build.build(cfg)
    return (_docking_fvi.fixed_point_gain(cfg, parts.planner.objective, parts.plan,
                                          parts.params), parts)


def test_the_fixed_point_is_the_lqr_gain_as_the_planning_step_shrinks_and_none_at_1_s():
    # the discounted continuous-time LQR of the lateral axis, Q = 42 [[1, 5], [5, 100]] (eq.
    # 7.5), R = c / 2 per (thrust fraction)^2, m = 20 t: K = R^-1 B^T P
    from torch_ctrl.classic.lqr import discounted_riccati
    fp, parts = _fixed_point("learner.plan_dt=0.02")
    p = parts.params
    a = torch.tensor([[0.0, p.rate_bound / p.error_bound], [0.0, 0.0]], dtype=torch.float64)
    b = torch.tensor([[0.0], [-p.thrust_max / (p.mass * p.rate_bound)]], dtype=torch.float64)
    q = 42 * torch.tensor([[p.error_bound ** 2, 5 * p.error_bound * p.rate_bound],
                           [5 * p.error_bound * p.rate_bound, 100 * p.rate_bound ** 2]],
                          dtype=torch.float64)
    c = 1.35
    k = -(b.T @ discounted_riccati(a, b, 2 * q, torch.eye(1, dtype=torch.float64) * c, 30.0)
          / c)[0]
    expected = (float(k[0]) * p.thrust_max / p.error_bound,
                float(k[1]) * p.thrust_max / p.rate_bound)
    assert fp["stable"]
    for axis in range(2):       # y and z differ only by their tiny orbital stiffness
        assert fp["k_p"][axis] == pytest.approx(expected[0], rel=0.02)
        assert fp["k_d"][axis] == pytest.approx(expected[1], rel=0.02)
    unstable, _ = _fixed_point("learner.plan_dt=1.0")
    assert not unstable["stable"]


def test_a_non_quadratic_reward_has_no_fixed_point_and_the_error_weight_has_one():
    assert _fixed_point("env.reward=linear")[0] is None
    assert _fixed_point("env.reward=linear", "learner.state_weight=error")[0]["stable"]


def test_a_killed_run_resumes_with_its_planned_value_and_ends_as_the_uninterrupted_run(
        tmp_path, monkeypatch, capsys):
    """Stopped after its 800 s checkpoint (as by a kill) and resumed from it, the run does not
    plan again and ends exactly as the uninterrupted run (float64, CPU)."""
    import train
    from torch_ctrl.io import load_checkpoint
    from torch_ctrl.trainers.ct_trainer import CTTrainer
    common = (*TINY, "env.duration=1200", "logger.checkpoint_every=2", "logger.progress_every=0")
    full = train.train(make_cfg(*common), tmp_path / "full")
    calls = {"n": 0}
    original = CTTrainer.step

    def dying_step(self):
        calls["n"] += 1
        if calls["n"] == 1000:                              # past the 800 s checkpoint
            raise KeyboardInterrupt
        original(self)
    monkeypatch.setattr(CTTrainer, "step", dying_step)
    with pytest.raises(KeyboardInterrupt):
        train.train(make_cfg(*common), tmp_path / "killed")
    monkeypatch.setattr(CTTrainer, "step", original)
    ck = tmp_path / "killed" / "checkpoint.pt"
    assert load_checkpoint(ck)["state"]["trainer"]["global_step"] == 800
    capsys.readouterr()
    resumed = train.train(make_cfg(*common, f"resume={ck}"), tmp_path / "resumed")
    assert "resumed from" in capsys.readouterr().out
    for key in ("trials_per_learner", "last_400s", "windows_inside_bounds", "run"):
        assert resumed[key] == full[key], key
    for key in ("k_p", "k_d", "fit_loss", "iterations_run", "fixed_point"):
        assert resumed["fvi"][key] == full["fvi"][key], key


def test_simulation_i_of_a_population_plans_and_flies_as_a_run_of_seed_plus_i():
    """The population contract (docs/architecture.md): planner and docking, bit for bit."""
    from torch_ctrl.experiments.docking import build_run, plan
    runs = []
    for population, seed in ((2, 0), (1, 1)):
        cfg = make_cfg(*TINY, f"population={population}", f"seed={seed}",
                       "logger.progress_every=0")
        trainer, _, _, parts = build_run(cfg)
        plan(parts, trainer)
        trainer.run()
        runs.append((parts.planner.history["fit_loss"],
                     list(parts.planner.value.parameters()), trainer.env.sim.x))
    (loss, weights, x), (loss1, weights1, x1) = runs
    assert torch.equal(loss[2:], loss1)                     # learners 2, 3: simulation 1
    assert all(torch.equal(w[2:], w1) for w, w1 in zip(weights, weights1))
    assert torch.equal(x[1:], x1)
