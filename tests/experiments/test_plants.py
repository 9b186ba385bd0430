"""The plant protocol (docs/plants.md): the tutorial's commands as written, a plant outside the
package through ``env._target_``, clear errors for bad plants, the one-off terminal penalty, and
the population and kill-and-resume contracts on the cart-pole."""

import importlib
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from tests.conftest import assert_killed_run_resumes_exactly, make_cfg
from torch_ctrl import experiments
from torch_ctrl.errors import ConfigError
from torch_ctrl.experiments.ct import build_run
from torch_ctrl.systems.cartpole import CartPole
from torch_ctrl.systems.pendulum import Pendulum
from torch_ctrl.systems.plant import Plant, Trials
from train import train

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "plants.md"
FENCE = re.compile(r"^```(\w+)(?: (\S+))?\n(.*?)^```", re.S | re.M)
# the cart-pole, small and short: a coarse grid, trials that end at the track and at 1 s
CARTPOLE = ["env=cartpole", "approximator.counts=[3,3,5,5]", "dtype=float64", "env.trial_time=1.0",
            "env.start=random", "env.track=0.3", "env.penalty_time=0", "policy.c=0.03"]   # terminated


def tutorial(workdir: Path) -> list[str]:
    """Write the tutorial's files into ``workdir``; return its shell commands."""
    commands = []
    for lang, path, body in FENCE.findall(DOC.read_text()):
        if path:
            (workdir / path).parent.mkdir(parents=True, exist_ok=True)
            (workdir / path).write_text(body)
        elif lang == "bash" and "PYTHONPATH=my_plants" in body:
            commands += [line for line in body.splitlines() if line.strip()]
    return commands


def shell(command: str, cwd: Path, timeout: int = 120) -> subprocess.CompletedProcess:
    """A documented ``python train.py ...`` line run as written, from ``cwd``."""
    words = shlex.split(command)
    env = dict(w.split("=", 1) for w in words if re.match(r"^[A-Z_]+=", w))
    args = [w for w in words if not re.match(r"^[A-Z_]+=", w)]
    assert args[:2] == ["python", "train.py"], command
    return subprocess.run([sys.executable, str(ROOT / "train.py"), *args[2:]], cwd=cwd,
                          env={**__import__("os").environ, **env, "MPLBACKEND": "Agg"},
                          capture_output=True, text=True, timeout=timeout)


@pytest.mark.slow    # 40 s in CI; a plant of another folder trains in a fast test below
def test_the_tutorial_plant_trains_from_the_docs_commands(tmp_path):
    commands = tutorial(tmp_path)
    assert len(commands) == 2 and len((tmp_path / "my_plants" / "my_plant.py").read_text()
                                      .splitlines()) < 60
    for command in commands:
        out = shell(command, tmp_path)
        assert out.returncode == 0, out.stderr
        assert "success_rate 1.00 | median first success trial 5" in out.stdout, out.stdout
    runs = sorted(tmp_path.glob("outputs/*/*/summary.json"))
    assert len(runs) == 2                              # outside the package, in the user's dir
    for run in runs:
        assert {p.name for p in (run.parent / "figures").glob("*.png")} >= {
            "value_function.png", "t_goal.png", "test_trial.png", "test_action.png"}


BAD = '''
import math
import torch
from dataclasses import dataclass
from typing import ClassVar
from torch_ctrl.systems.plant import ODEPlant


@dataclass(frozen=True)
class Good(ODEPlant):
    u_max: float = 1.0
    trial_time: float = 1.0
    state_dim: ClassVar[int] = 2
    action_dim: ClassVar[int] = 1
    periodic: ClassVar[tuple] = (False, False)
    RULES: ClassVar[dict] = {**ODEPlant.RULES, "u_max": "positive"}
    state_low = (-1.0, -1.0)
    state_high = (1.0, 1.0)

    def f(self, x, u):
        return torch.stack([x[..., 1], u[..., 0]], -1)

    def reward(self, x, u):
        return -x[..., 0] ** 2

    def initial_state(self, generator):
        return torch.tensor([0.5, 0.0], dtype=torch.float64)

    def goal(self, x):
        return x[..., 0].abs() < 0.1


class WrongF(Good):
    def f(self, x, u):
        return torch.zeros(x.shape[0], 3, dtype=x.dtype)


class WrongReward(Good):
    def reward(self, x, u):
        return x[..., :1]


class TransposedF(Good):
    def f(self, x, u):
        return torch.stack([x[..., 1], u[..., 0]])            # no dim=-1: (2, B), not (B, 2)


class TransposedReward(Good):
    def reward(self, x, u):
        return -(torch.stack([x[..., 0], x[..., 1]]) ** 2).sum(-1)   # (2,): summed over B


class FlatOnly(Good):
    def f(self, x, u):
        return torch.cat([x[:, 1:], u[:, :1]], 1)            # (B, n) only, not (..., n)


class Infinite(Good):
    state_high = (math.inf, 1.0)


class ExtraPeriodic(Good):
    periodic = (False, False, True)


class Degrees(Good):
    periodic = (True, False)
    state_low, state_high = (0.0, -1.0), (360.0, 1.0)


class NoGoal(Good):
    goal = ODEPlant.goal


class Held(Good):
    goal_state = (0.0, 0.0)


class Moving(Good):
    goal_state = (0.0, 0.5)


class Valley(Held):
    def reward(self, x, u):
        return x[..., 0] ** 2


class NoF:
    state_dim, action_dim, periodic, u_max, dt = 1, 1, (False,), 1.0, 0.1
    state_low, state_high = (-1.0,), (1.0,)
    goal_name, success_time = "t_goal", 1.0
    RULES = {}

    def trials(self, population, generators, dtype, device, fixed_start=False):
        raise AssertionError("never built")
'''


@pytest.fixture
def bad_plants(tmp_path, monkeypatch):
    (tmp_path / "bad_plants.py").write_text(BAD)
    monkeypatch.syspath_prepend(str(tmp_path))
    return tmp_path


@pytest.mark.parametrize("target, extra, message", [
    ("WrongF", [], r"plant bad_plants.WrongF: f returned \(3, 3\) for a batch of 3 states: "
                   r"expected shape \(3, 2\) \(docs"),
    ("WrongReward", [], r"plant bad_plants.WrongReward: reward returned \(3, 1\)"),
    ("FlatOnly", [], r"plant bad_plants.FlatOnly: f fails on a batch of states of shape "
                     r"\(2, 3\) \(RuntimeError: "),
    ("Infinite", [], r"plant bad_plants.Infinite: state_high=\[inf, 1.0\] must be 2 finite"),
    ("ExtraPeriodic", [], r"plant bad_plants.ExtraPeriodic: periodic=\(False, False, True\) "
                          r"must give one true/false per state dimension \(state_dim=2\)"),
    ("Good", ["+env.dt=0.3"], r"plant bad_plants.Good: dt=0.3 does not divide trial_time=1.0"),
    ("Good", ["+env.penalty_time=0.01"], r"dt=0.02 does not divide penalty_time=0.01"),
    ("Good", [], None),
    ("Good", ["+env.u_max=-1"], r"env.u_max=-1 is invalid: must be a finite number > 0"),
    ("Good", ["+env.umax=1"], r"env.umax=1: task ct does not read this key"),
    ("Degrees", [], r"periodic dimension 0 must be -pi, pi \(an angle in radians\), not 0.0, 360"),
    ("NoGoal", [], r"plant bad_plants.NoGoal: goal fails .*NoGoal must define goal\(x\)"),
    ("NoF", [], r"model.kind=known: plant bad_plants.NoF has no dynamics f"),
    ("Good", ["init=lqr"], r"init.kind=lqr: plant bad_plants.Good: goal_state is missing"),
    ("Held", ["init=lqr", "init.floor=-1"], None),
    ("Held", ["init=lqr"], None),        # init.floor=null: tau_v times the lowest reward
    ("Held", ["init=lqr", "init.floor=0"], r"init.floor=0 is invalid: the LQR start would be "
                                           r"flat; it must be below tau_v r\(goal_state\) = -?0"),
    ("Moving", ["init=lqr"], r"plant bad_plants.Moving: goal_state is not an equilibrium: "
                             r"f\(goal_state, 0\)=\[0.5, 0.0\]"),
    ("Valley", ["init=lqr"], r"plant bad_plants.Valley: goal_state admits no LQR value: the "
                             r"reward's Hessian at the goal is not negative semidefinite"),
    ("Nope", [], r"env._target_=bad_plants.Nope: the module bad_plants \(.*bad_plants.py\) "
                 r"has no class Nope \(its classes: "),
])
def test_a_bad_plant_is_refused_naming_the_plant_and_member(bad_plants, target, extra, message):
    cfg = make_cfg("env=custom", f"env._target_=bad_plants.{target}", *extra)
    if message is None:                                  # the good plant passes every check
        experiments.validate(cfg)
        return
    with pytest.raises(ConfigError, match=message):
        experiments.validate(cfg)


@pytest.mark.parametrize("target, member, got, hint", [
    ("TransposedF", "f", "(2, 3)", "the batch on the wrong axis? stack or concatenate along "
                                   "dim=-1"),
    ("TransposedReward", "reward", "(2,)", "no axis of the batch's 3: reduced over the batch, "
                                           "not the state? reduce along dim=-1")])
def test_a_transposed_f_or_reward_is_refused_before_training_at_every_population(
        bad_plants, tmp_path, target, member, got, hint):
    """``torch.stack([v, u[..., 0]])`` without ``dim=-1`` gives ``(2, B)``: on a batch of 2
    states of this 2-D plant that is the expected shape, so a probe of 2 states let it through
    (population 4 then failed deep in ct/model.py, population 2 trained on transposed dynamics;
    issue 34). The probe's 3 states refuse it, naming the plant and member, at every size."""
    plant = getattr(importlib.import_module("bad_plants"), target)()   # the fixture's module
    x2, u2 = torch.zeros(2, 2, dtype=torch.float64), torch.zeros(2, 1, dtype=torch.float64)
    out = getattr(plant, member)(x2, u2)
    assert tuple(out.shape) == ((2, 2) if member == "f" else (2,))   # what fooled 2 states
    expected = "(3, 2)" if member == "f" else "(3,)"
    message = (rf"^plant bad_plants.{target}: {member} returned {re.escape(got)} for a batch of 3 "
               rf"states: expected shape {re.escape(expected)} \({re.escape(hint)}\)")
    for population in (1, 2, 4, 3):
        run = tmp_path / f"run{population}"
        with pytest.raises(ConfigError, match=message):
            train(make_cfg("env=custom", f"env._target_=bad_plants.{target}",
                           f"population={population}", "trials=1", "logger=none"), run)
        assert not (run / "summary.json").exists() and not (run / "checkpoint.pt").exists()


BROKEN = "import not_installed_dependency_34\n\n\nclass Plant:\n    pass\n"
NEEDS_DEP = r"it imports not_installed_dependency_34, which is not installed$"


@pytest.mark.parametrize("overrides, message", [
    (["env=custom", "env._target_=no_such_module_34.Plant"],
     r"^env._target_=no_such_module_34.Plant: no module named no_such_module_34 on the Python "
     r"path"),
    (["env=custom", "env._target_=torch_ctrl.systems.no_such_34.Plant"],
     r"the module torch_ctrl.systems \(.*\) has no module or class no_such_34$"),
    (["env=custom", "env._target_=broken_plants.Plant"],
     r"^env._target_=broken_plants.Plant: the module broken_plants \(.*broken_plants.py\) was "
     r"found but its own import fails: " + NEEDS_DEP),
    (["env=custom", "env._target_=bad_plants.torch"],
     r"bad_plants.torch is a module, not a class"),
    (["experiment=gym_pendulum", "env.design=broken_plants.Plant"],
     r"^env.design=broken_plants.Plant: the module broken_plants .* " + NEEDS_DEP),
    (["experiment=gym_pendulum", "env.design=bad_plants.NoDesign"],
     r"^env.design=bad_plants.NoDesign: the module bad_plants .* has no class NoDesign"),
])
def test_a_plant_or_design_that_cannot_be_imported_is_told_by_its_cause(bad_plants, overrides,
                                                                        message):
    """No such module, no such class in it, the module's own import failing (the dependency it
    misses named), in one line (issue 34)."""
    (bad_plants / "broken_plants.py").write_text(BROKEN)
    with pytest.raises(ConfigError) as exc:
        experiments.validate(make_cfg(*overrides))
    assert re.search(message, str(exc.value)) and "\n" not in str(exc.value), str(exc.value)


def test_a_bad_plant_exits_2_with_one_line(bad_plants):
    """A plant that cannot be imported: exit 2, one line on stderr naming the cause, nothing on
    stdout (Hydra's own timestamped ERROR record of the import was printed there, issue 34)."""
    out = subprocess.run([sys.executable, str(ROOT / "train.py"), "env=custom",
                          "env._target_=bad_plants.Nope"], cwd=bad_plants,
                         env={**__import__("os").environ, "PYTHONPATH": str(bad_plants)},
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2
    assert out.stdout == ""
    assert out.stderr.count("\n") == 1
    assert re.fullmatch(r"config error: env._target_=bad_plants.Nope: the module bad_plants "
                        r"\(.*\) has no class Nope \(its classes: .*Good.*\)\n", out.stderr)


def test_the_good_plant_of_another_folder_trains(bad_plants, tmp_path):
    summary = train(make_cfg("env=custom", "env._target_=bad_plants.Good", "population=2",
                             "trials=2", "logger=none"), tmp_path / "run")
    assert summary["plant"] == "bad_plants.Good" and len(summary["t_goal"][0]) == 2


def test_plants_satisfy_the_protocol():
    for plant in (Pendulum(), CartPole()):
        assert isinstance(plant, Plant)
        assert isinstance(plant.trials(2, [], torch.float64, "cpu"), Trials)
    from torch_ctrl.experiments import docking
    trainer, *_ = docking.build_run(make_cfg("experiment=docking_ctrl", "env.duration=10"))
    assert isinstance(trainer.env, Trials)
    model = trainer.model.system
    assert all(hasattr(model, m) for m in ("state_dim", "action_dim", "periodic", "state_low",
                                           "state_high", "u_max", "dt", "f"))


def test_a_zero_penalty_time_terminates_with_the_one_off_reward():
    plant = CartPole(track=0.05, penalty_time=0.0, penalty_reward=-3.0, trial_time=2.0)
    trials = plant.trials(2, [], torch.float64, "cpu")
    push = torch.tensor([[10.0], [0.0]], dtype=torch.float64)     # learner 0 leaves the track
    rewards = []
    for step in range(200):
        tr = trials.step(push)
        rewards.append(tr.reward[0])
        if bool(tr.ended[0]):
            break
    assert bool(tr.terminated[0]) and bool(tr.restarted[0]) and not bool(tr.ended[1])
    assert float(tr.reward[0]) == -3.0 and float(tr.metrics["duration"][0]) < 2.0
    assert float(tr.metrics["return"][0]) == pytest.approx(       # the one-off -3 counted once
        -3.0 + sum(float(r) for r in rewards[:-1]) * plant.dt)
    assert torch.equal(trials.x[0], plant.initial_state(None).to(trials.x))   # restarted


@pytest.mark.parametrize("init", ["init=zero", "init=lqr"])
def test_the_cartpole_keeps_the_population_contract(init):
    def run(population, seed):
        trainer, _ = build_run(make_cfg(*CARTPOLE, init, f"population={population}",
                                        f"seed={seed}", "trials=3"))
        trainer.run()
        return trainer
    batch = run(3, 7)
    for i in range(3):
        single = run(1, 7 + i)
        for name in ("t_up", "duration", "return", "td_rms"):       # as tests/ct/test_population
            assert torch.allclose(batch.history[name][i], single.history[name][0], atol=1e-10,
                                  equal_nan=True), name
        for pb, ps in zip(batch.learner.value.parameters(), single.learner.value.parameters()):
            assert torch.allclose(pb[i], ps[0], atol=1e-10)
    assert (batch.history["duration"] < 1.0).any()                  # some left the track
    assert not torch.equal(batch.history["return"][0], batch.history["return"][1])


@pytest.mark.slow   # 10-30 s; test_pendulum_run's fast SIGKILL test keeps the ct task's contract
# (with the preset's LQR start: a resumed run keeps the checkpoint's weights, not a new start)
def test_a_killed_cartpole_run_resumes_exactly(tmp_path):
    assert_killed_run_resumes_exactly(
        [*CARTPOLE, "init=lqr", "population=2", "trials=12", "logger.checkpoint_every=1",
         "learner.test_trial=false", "logger.tensorboard=false", "logger.figures=false"],
        tmp_path)


def test_an_older_pendulum_config_reads_as_the_ct_task():
    from torch_ctrl.experiments._legacy import comparable, with_legacy_defaults
    from omegaconf import OmegaConf
    old = OmegaConf.create({"task": "pendulum", "env": {"name": "pendulum", "mass": 1.0}})
    new = with_legacy_defaults(old)
    assert new.task == "ct" and new.env._target_ == "torch_ctrl.systems.pendulum.Pendulum"
    assert "name" not in new.env
    assert comparable({"task": "pendulum", "env.name": "pendulum", "env.mass": 1.0}) == {
        "task": "ct", "env._target_": "torch_ctrl.systems.pendulum.Pendulum", "env.mass": 1.0}
