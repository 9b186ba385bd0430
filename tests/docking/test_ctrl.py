"""The continuous-time learner on the docking (thesis 7.2-7.3, issue 9): PD-shaped start, terminal
TD update, trials that succeed without a restart, resume, faults and config errors."""

from __future__ import annotations

import json
import math
import signal

import pytest
import torch

import train
from tests.conftest import make_cfg
from torch_ctrl import experiments
from torch_ctrl.approximators import NRBF
from torch_ctrl.ct.policy import ValueGradientPolicy
from torch_ctrl.ct.value import ValueLearner
from torch_ctrl.errors import ConfigError
from torch_ctrl.experiments import _docking_build
from torch_ctrl.experiments.docking import build_run
from torch_ctrl.io import load_checkpoint
from torch_ctrl.systems.docking.lateral import LateralErrorModel
from torch_ctrl.systems.docking.simulator import DockingSim
from torch_ctrl.systems.transition import Transition
from torch_ctrl.trainers.ct_trainer import CTTrainer

FAST = ("env.controller_dt=1.0", "learner.integrator=exact",
        "policy.exploration.discretisation=unit", "logger=none")


def grid_inside_bounds(points: int = 25) -> torch.Tensor:
    g = torch.linspace(-0.98, 0.98, points, dtype=torch.float64)
    return torch.stack(torch.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)


@pytest.mark.parametrize("approximator", ["nrbf", pytest.param("mlp", marks=pytest.mark.slow)])
def test_pd_start_commands_the_pd_law_within_one_percent(approximator):
    extra = ("approximator.hidden=[32,32]", "init.grid_points=13") if approximator == "mlp" \
        else ()
    cfg = make_cfg("experiment=docking_ctrl", "population=2", f"approximator={approximator}",
                   *FAST, *extra)
    trainer = build_run(cfg)[0]
    states = grid_inside_bounds()                                        # (B, 2), inside bounds
    x = states.repeat(trainer.P, 1, 1)                                   # (2P, B, 2)
    x.requires_grad_(True)
    v = trainer.learner.value(x)[..., 0]
    (grad_x,) = torch.autograd.grad(v.sum(), x)
    p = trainer.env.sim.p
    pd = _docking_build.lateral_pd(p, p.loops["lateral"].bandwidth, p.loops["lateral"].damping,
                                   trainer.P, torch.float64, torch.device("cpu"))
    u = torch.stack([trainer.policy.act(x[:, b].detach(), grad_x[:, b], None)
                     for b in range(len(states))], 1)                   # (2P, B, 1)
    target = pd.k_e[0] * states[:, :1] + pd.k_r[0] * states[:, 1:2]
    unsaturated = target.abs() < 1
    for j in range(trainer.P):
        u_j = u[j]
        assert unsaturated.sum() > 100
        assert (u_j - target.clamp(-1, 1))[unsaturated].abs().max() < 0.01   # of u_max
        assert (u_j - target.clamp(-1, 1)).abs().max() < 0.01                # saturated too


class ScriptedEnv:
    """Two learners at fixed states; learner 0 fails at step 2 with a penalty of -25."""

    metrics = ("duration",)

    def __init__(self) -> None:
        self.P, self.dt = 2, 0.02
        self.x = torch.tensor([[0.3, -0.2], [0.1, 0.4]], dtype=torch.float64)
        self.k = 0

    def step(self, u, active=None) -> Transition:
        self.k += 1
        fail = torch.tensor([self.k == 2, False])
        reward = torch.where(fail, torch.tensor(-25.0, dtype=torch.float64),
                             torch.tensor([-0.1, -0.2], dtype=torch.float64))
        self.x = self.x + 0.01 * u                       # the action moves the state a little
        metrics = {"duration": torch.full((2,), float(self.k), dtype=torch.float64)}
        return Transition(reward, fail, fail, fail, metrics)

    def state_dict(self):
        return {}


class GainOne:
    learns, action_dim = False, 1

    def gain_vjp(self, x, a):
        return a[:, 1:2]


def test_terminal_penalty_enters_the_td_error():
    """At the step after a failure, delta = (R - V(x_prev)) / dt on the pre-failure state, the
    trace is updated with dV/dw there, the weights move by dt eta delta e, then the trace is 0."""
    value = NRBF(2, [-1, -1], [1, 1], [5, 5], 1, [False, False], 1.0).double()
    with torch.no_grad():
        value.weight.copy_(torch.linspace(-1, 1, 50, dtype=torch.float64).view(2, 25, 1))
    learner = ValueLearner(value, dt=0.02, tau_v=1.0, kappa=0.1, eta_v=2.0)
    trainer = CTTrainer(ScriptedEnv(), learner, ValueGradientPolicy(GainOne(), 1.0, 0.1), None,
                        trials=3)
    trainer.step()
    trainer.step()                                       # learner 0 crosses here
    assert trainer.terminal.tolist() == [True, False] and trainer.has_prev[0]
    x_fail = trainer.x_prev[0].clone()                   # the state it acted from
    w0, e0 = value.weight[0].clone(), learner.traces[0][0].clone()
    phi = value.features(x_fail.view(1, 1, 2).expand(2, 1, 2))[0, 0]   # dV/dw at x_fail
    v_fail = float((phi * w0[:, 0]).sum())
    trainer.step()
    delta = (-25.0 - v_fail) / 0.02
    e_new = (1 - 0.02 / 0.1) * e0[:, 0] + 0.02 * phi
    want = w0[:, 0] + 0.02 * 2.0 * delta * e_new
    torch.testing.assert_close(value.weight[0, :, 0], want, rtol=1e-12, atol=1e-12)
    assert learner.traces[0][0].abs().max() == 0         # the failed trial ends with its update
    assert learner.traces[0][1].abs().max() > 0          # the other learner goes on
    assert not trainer.terminal.any()


def test_success_closes_a_trial_without_restarting_state_traces_or_noise():
    cfg = make_cfg("experiment=docking_ctrl", "population=1", *FAST, "env.success_time=20",
                   "env.duration=200")
    trainer = build_run(cfg)[0]
    seen = []

    def watch(tr, tr_step):
        if bool(tr_step.ended.any()):
            seen.append((tr_step.restarted.clone(), tr.noise.cursor.clone(),
                         [e.clone() for e in tr.learner.traces], tr.env.sim.x.clone(),
                         tr.has_prev.clone()))
    trainer.register("post_step", watch)
    trainer.run()
    assert len(seen) == int(trainer.completed[0]) >= 10 - 1          # about 200 s / 20 s
    successes = [s for s in seen if not s[0].any()]
    assert len(successes) >= 3
    last_restart = 0
    for k, (restarted, cursor, traces, _, has_prev) in enumerate(seen):
        if restarted.any():
            last_restart = k + 1
            continue
        assert has_prev.all()                           # the next step learns as usual
        assert (cursor == 20 * (k + 1 - last_restart)).all()   # the noise went on
        assert all(e.abs().max() > 0 for e in traces)   # the traces went on
        assert trainer.history["success"][0, k] == 1


@pytest.mark.slow
def test_docking_resume_equals_the_uninterrupted_run(tmp_path, monkeypatch):
    """A run stopped at an arbitrary step after its second checkpoint (as by a kill) and resumed
    from that checkpoint ends exactly as the uninterrupted run (float64, CPU)."""
    common = ("experiment=docking_ctrl", "population=2", "seed=3", "env.controller_dt=1.0",
              "learner.integrator=exact", "policy.exploration.discretisation=unit",
              "env.duration=2400", "logger.checkpoint_every=2",
              "logger.tensorboard=false", "logger.figures=false", "env.success_time=200",
              "env.disturbance.amplitude=[0.25,0.25]")
    full = train.train(make_cfg(*common), tmp_path / "full")
    assert full["failures_per_simulation"] > 0            # the run has failures and successes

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
    resumed = train.train(make_cfg(*common, f"resume={ck}"), tmp_path / "resumed")
    for key in ("trials_per_learner", "last_400s", "failures", "windows_inside_bounds", "run",
                "last_400s_reward_7_5_per_s"):
        assert resumed[key] == full[key], key
    a = load_checkpoint(tmp_path / "full" / "checkpoint.pt")["state"]["trainer"]
    b = load_checkpoint(tmp_path / "resumed" / "checkpoint.pt")["state"]["trainer"]
    assert torch.equal(a["value"]["weight"], b["value"]["weight"])
    assert torch.equal(a["env"]["sim"]["x"], b["env"]["sim"]["x"])


@pytest.mark.slow
def test_a_non_finite_plant_stops_with_a_summary_and_a_checkpoint(tmp_path, monkeypatch):
    original = DockingSim.advance

    def faulty(self):
        if self.tick == 300:
            self.x[1, 2] = float("nan")
        return original(self)
    monkeypatch.setattr(DockingSim, "advance", faulty)
    cfg = make_cfg("experiment=docking_ctrl", "population=2", "env.controller_dt=1.0",
                   "learner.integrator=exact", "policy.exploration.discretisation=unit",
                   "env.duration=800", "logger.tensorboard=false", "logger.figures=false")
    summary = train.train(cfg, tmp_path)
    assert summary["status"] == "diverged"
    assert "simulation 1" in summary["error"] and "t=301 s" in summary["error"]
    disk = json.loads((tmp_path / "summary.json").read_text())
    assert disk["status"] == "diverged" and disk["simulated_s"] == 301.0
    assert disk["objective"] is None and disk["windows_done"] == 0      # nothing looks perfect
    assert not disk["all_windows_inside_bounds"] and disk["last_400s"]["rms_e_p2p"] is None
    state = load_checkpoint(tmp_path / "checkpoint.pt")["state"]["trainer"]
    assert all(math.isfinite(v) for v in state["env"]["sim"]["x"].flatten().tolist())


def test_a_run_whose_every_learner_froze_flies_on_to_its_end(tmp_path):
    """The thesis's learned model at 1 s diverges (docs/docking.md): its only learner freezes
    and the PD fallback flies on; the trial ends after that report nothing new (they once
    looped without end: no running learner bounded the reports)."""
    def hung(signum, frame):
        raise TimeoutError("the run did not end")
    previous = signal.signal(signal.SIGALRM, hung)
    signal.alarm(120)
    try:
        summary = train.train(make_cfg("experiment=docking_ctrl", "model=nrbf", "population=1",
                                       "env.duration=800", *FAST), tmp_path)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    assert sorted(d["learner"] for d in summary["diverged"]) == [0, 1]   # both axis learners
    assert summary["simulated_s"] == 800.0 and summary["windows_done"] == 2


@pytest.mark.parametrize("overrides, key", [
    (("env.reward=quadratic",), "env.reward"),
    (("init.bandwidth=null",), "init.bandwidth"),
    (("controller.input=4",), "approximator.counts"),
    (("controller.input=3",), "controller.input"),
    (("init=random", "init.scale=-1"), "init.scale"),
    (("env.controller_dt=1.0",), "learner.integrator"),
    (("env.controller_dt=1.0", "learner.integrator=exact"), "policy.exploration.discretisation"),
    (("policy.exploration.v0=[0,0]", "policy.exploration.v1=[1,-1]"), "policy.exploration.v1"),
    (("policy.squash=tanh",), "policy.squash"),
    (("policy.squash=atan",), "policy.squash"),
])
def test_bad_docking_ctrl_values_name_their_key(overrides, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        experiments.validate(make_cfg("experiment=docking_ctrl", *overrides))


def test_four_dimensional_input_with_a_four_dimensional_grid_builds():
    cfg = make_cfg("experiment=docking_ctrl", "controller.input=4",
                   "approximator.counts=[5,5,5,5]", "init=zero", *FAST)
    experiments.validate(cfg)
    trainer = build_run(cfg)[0]
    assert trainer.env.x.shape == (16, 4)


@pytest.mark.parametrize("network", ["nrbf", "mlp"])
def test_learned_affine_model_starts_at_the_design_gain(network):
    """``init=pd`` with ``model=affine``: the gain network starts as the design ``df/du``
    (``init.model_gain=design``), so the PD-shaped value commands PD from the first step;
    ``init.model_gain=zero`` starts the gain (and so the command) at zero."""
    extra = ("model=mlp", "model.kind=affine") if network == "mlp" else ("model=affine",)
    cfg = make_cfg("experiment=docking_ctrl", "population=2", *FAST, *extra)
    trainer = build_run(cfg)[0]
    x = grid_inside_bounds(7).repeat(trainer.P, 1, 1)                    # (2P, B, 2)
    gain = trainer.policy.model.networks[1](x)                          # (2P, B, n m)
    design = _docking_build._design_gain(LateralErrorModel(trainer.env.sim), torch.float64)
    assert design.abs().max() > 0
    assert torch.allclose(gain, design.flatten().expand_as(gain), rtol=0, atol=1e-12)
    zero = build_run(make_cfg("experiment=docking_ctrl", "population=2", *FAST, *extra,
                              "init.model_gain=zero"))[0]
    assert zero.policy.model.networks[1](x).abs().max() == 0


def test_checkpoints_of_runs_older_than_the_new_init_and_decay_keys_still_match(tmp_path):
    """Checkpoints written before ``init.iterations``, ``init.model_gain`` and
    ``policy.exploration.decay_time`` existed (none of them in the saved config), and while they
    were compared (the first two at their values then), resume under today's defaults; a real
    difference is still refused; the saved config of an old run validates again."""
    from omegaconf import OmegaConf

    from torch_ctrl.config import flatten
    from torch_ctrl.errors import CheckpointMismatchError
    from torch_ctrl.experiments._legacy import comparable, with_legacy_defaults
    from torch_ctrl.experiments.docking import RESUMABLE, _checkpoint_config
    from torch_ctrl.io import load_checkpoint, save_checkpoint
    cfg = make_cfg("experiment=docking_ctrl", *FAST)
    full = {k: v for k, v in flatten(cfg).items() if not k.startswith(RESUMABLE)}
    before = {k: v for k, v in full.items()
              if k not in ("init.iterations", "init.model_gain", "policy.exploration.decay_time")}
    between = {**before, "init.iterations": 30, "policy.exploration.decay_time": "null"}
    for name, saved in (("before", before), ("between", between), ("now", full)):
        save_checkpoint(tmp_path / f"{name}.pt", {"x": torch.zeros(1)}, saved)
        load_checkpoint(tmp_path / f"{name}.pt", _checkpoint_config(cfg), normalise=comparable)
    changed = {**before, "learner.tau_v": 7.0}
    save_checkpoint(tmp_path / "changed.pt", {"x": torch.zeros(1)}, changed)
    with pytest.raises(CheckpointMismatchError, match=r"learner\.tau_v"):
        load_checkpoint(tmp_path / "changed.pt", _checkpoint_config(cfg), normalise=comparable)
    old = OmegaConf.to_container(cfg, resolve=True)
    del old["init"]["iterations"], old["init"]["model_gain"]
    del old["policy"]["exploration"]["decay_time"]
    restored = with_legacy_defaults(OmegaConf.create(old))
    experiments.validate(restored)
    assert restored.init.iterations == 30 and restored.init.model_gain == "zero"


def test_a_pre_refusal_one_second_run_is_still_evaluated(tmp_path):
    """A 1 s run saved with the Euler noise filter (refused there since) is evaluated: the
    evaluation is greedy, so ``run_config`` reads it with the unit filter."""
    from omegaconf import OmegaConf

    from torch_ctrl.experiments import evaluate
    cfg = make_cfg("experiment=docking_ctrl", "env.controller_dt=1.0", "learner.integrator=exact",
                   "logger=none")
    (tmp_path / ".hydra").mkdir()
    OmegaConf.save(cfg, tmp_path / ".hydra" / "config.yaml")
    with pytest.raises(ConfigError, match=r"policy\.exploration\.discretisation"):
        experiments.validate(cfg)
    assert evaluate.run_config(tmp_path / "checkpoint.pt").policy.exploration.discretisation \
        == "unit"
