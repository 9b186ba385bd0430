"""env=gym (torch_ctrl.systems.gym): a Gymnasium environment as a plant (issue 20, docs/gym.md).

A toy environment of known numbers checks the adapter's contract (state map and unwrapped
angles, reward rate and dt, terminated against truncated, same-step autoreset, the population
contract); Gymnasium's own ids check the presets and the errors."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

from tests.conftest import make_cfg
from torch_ctrl import experiments
from torch_ctrl.errors import ConfigError
from torch_ctrl.experiments.ct import build_run
from torch_ctrl.systems.gym import GymPlant, make_env, presets

SPIN = 1.0          # rad per step of the toy's angle
TOY, TOY_INF = "torch_ctrl_test/Spinner-v0", "torch_ctrl_test/SpinnerUnbounded-v0"


class Spinner(gym.Env):
    """Angle ``a`` turning ``SPIN`` rad a step from a random start, position ``p += action``;
    reward ``p`` per step; terminated at ``p >= 5``; observation ``(cos a, sin a, p)``."""

    dt = 0.1

    def __init__(self, bounded: bool = True) -> None:
        high = np.array([1.0, 1.0, 10.0 if bounded else np.inf])
        self.observation_space = gym.spaces.Box(-high, high, dtype=np.float64)
        self.action_space = gym.spaces.Box(np.array([-1.0]), np.array([3.0]), dtype=np.float64)

    def _obs(self) -> np.ndarray:
        return np.array([math.cos(self.a), math.sin(self.a), self.p])

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.a, self.p = float(self.np_random.uniform(-math.pi, math.pi)), 0.0
        return self._obs(), {}

    def step(self, action):
        self.a += SPIN
        self.p += float(action[0])
        return self._obs(), self.p, self.p >= 5.0, False, {}


gym.register(TOY, entry_point=Spinner, max_episode_steps=8)
gym.register(TOY_INF, entry_point=Spinner, kwargs={"bounded": False}, max_episode_steps=8)
STATE = [{"cos": 0, "sin": 1}, {"obs": 2}]
ROOT = Path(__file__).resolve().parents[2]


def toy(**keys) -> GymPlant:
    return GymPlant(TOY, state=STATE, success_return=10.0, **keys)


def test_state_map_region_dt_and_action_scaling_of_pendulum():
    plant = GymPlant("Pendulum-v1")
    assert (plant.state_dim, plant.action_dim, plant.periodic) == (2, 1, (True, False))
    assert plant.state_low == pytest.approx([-math.pi, -8.0])
    assert plant.state_high == pytest.approx([math.pi, 8.0])
    assert plant.dt == 0.05 and plant.success_return == -200.0 and plant.model == "affine"
    theta = torch.tensor([0.3, -2.9, 3.1])
    obs = torch.stack([theta.cos(), theta.sin(), torch.tensor([1.0, -7.0, 0.5])], -1)
    assert torch.allclose(plant.state(obs), torch.stack([theta, obs[:, 2]], -1), atol=1e-6)
    u = torch.tensor([[1.0], [-1.0], [0.25], [9.0]])
    assert plant.action(u)[:, 0].tolist() == [2.0, -2.0, 0.5, 2.0]   # scaled, clipped


def test_asymmetric_action_box_and_given_keys_win():
    plant = toy(dt=0.25)
    assert plant.dt == 0.25 and GymPlant(TOY, state=STATE, success_return=1.0).dt == 0.1
    assert plant.action(torch.tensor([[-1.0], [0.0], [1.0]]))[:, 0].tolist() == [-1.0, 1.0, 3.0]
    assert plant.state_low == pytest.approx([-math.pi, -10.0])
    assert GymPlant(TOY, state=STATE, success_return=1.0, state_low=[-math.pi, -2.0],
                    state_high=[math.pi, 2.0]).state_high == pytest.approx([math.pi, 2.0])


def test_angles_unwrapped_along_a_trial_reward_rate_and_ends():
    """The angle goes on past pi within a trial; the reward is r / dt, the one-off r where
    terminated; terminated (p >= 5) against truncated (8 steps)."""
    plant = toy()
    trials = plant.trials(2, [torch.Generator().manual_seed(s) for s in (3, 4)], torch.float64)
    a0 = trials.x[:, 0].clone()
    # copy 0: action 0, p stays 0 (truncated at 8 steps); copy 1: action 3, p = 3, 6
    # (terminated at step 2)
    u = torch.tensor([[-0.5], [1.0]])
    tr = trials.step(u)
    assert torch.allclose(trials.x[:, 0], a0 + SPIN)
    assert tr.reward.tolist() == pytest.approx([0.0, 3.0 / 0.1])
    assert not tr.ended.any()
    tr = trials.step(u)
    assert tr.terminated.tolist() == [False, True] and tr.restarted.tolist() == [False, True]
    assert float(tr.reward[1]) == pytest.approx(6.0)                     # one-off: r itself
    assert float(tr.metrics["return"][1]) == pytest.approx(9.0)          # 3 + 6
    assert float(tr.metrics["success"][1]) == 0.0 and float(tr.metrics["duration"][1]) == 0.2
    assert float(trials.x[1, 1]) == 0.0 and -math.pi <= float(trials.x[1, 0]) < math.pi
    for _ in range(5):                               # copy 0: steps 3-7, angle past pi
        tr = trials.step(u)
    assert float(trials.x[0, 0]) == pytest.approx(float(a0[0]) + 7 * SPIN)
    assert float(trials.x[0, 0]) > math.pi
    tr = trials.step(u)                              # step 8: the time limit
    assert tr.ended[0] and tr.restarted[0] and not tr.terminated[0]
    assert float(tr.reward[0]) == 0.0 and float(tr.metrics["duration"][0]) == pytest.approx(0.8)


def test_same_step_autoreset_gives_the_next_trials_start():
    """At the step a trial ends, ``x`` already holds the next trial's start, the one a single
    environment seeded alike resets to."""
    plant = toy()
    trials = plant.trials(1, [torch.Generator().manual_seed(7)], torch.float64)
    env = make_env(TOY)
    obs, _ = env.reset(seed=7)
    assert torch.allclose(trials.x[0], plant.state(torch.as_tensor(obs)))
    u = torch.tensor([[1.0]])                        # action 3: terminated at step 2
    for _ in range(2):
        tr = trials.step(u)
        env.step(np.array([3.0]))
    assert tr.restarted[0]
    obs, _ = env.reset()                             # the next start of the same generator
    assert torch.allclose(trials.x[0], plant.state(torch.as_tensor(obs)))


def test_population_contract_copy_i_is_a_single_run_at_seed_plus_i():
    plant = toy()
    gens = [torch.Generator().manual_seed(5 + i) for i in range(3)]
    pop = plant.trials(3, gens, torch.float64)
    one = plant.trials(1, [torch.Generator().manual_seed(6)], torch.float64)
    assert torch.equal(pop.x[1], one.x[0])
    cfg = lambda *o: make_cfg("env=gym", f"env.id={TOY}", "model=affine", "env.state="  # noqa: E731
                              "[{cos:0,sin:1},{obs:2}]", "env.success_return=10", "trials=3",
                              "dtype=float64", "approximator.counts=[5,5]", "logger=none",
                              "model.network.counts=[3,3]", "trainer.compile=false", *o)
    runs = []
    for overrides in (("population=2", "seed=10"), ("population=1", "seed=11")):
        trainer, _ = build_run(cfg(*overrides))
        trainer.run()
        runs.append(trainer.history["return"])
    assert torch.equal(runs[0][1], runs[1][0])
    assert not torch.equal(runs[0][0], runs[0][1])


def test_compiled_learner_beside_the_eager_environment_equals_eager():
    """``trainer.compile=true`` on a Gymnasium plant compiles the learner's part of the step
    and leaves the environment's (numpy) eager: the same weights and returns as eager."""
    cfg = lambda mode: make_cfg("env=gym", f"env.id={TOY}", "model=affine", "trials=3",  # noqa: E731
                                "env.state=[{cos:0,sin:1},{obs:2}]", "env.success_return=10",
                                "population=2", "dtype=float64", "approximator.counts=[5,5]",
                                "model.network.counts=[3,3]", "logger=none",
                                f"trainer.compile={mode}")
    runs = []
    for mode in ("true", "false"):
        trainer, _ = build_run(cfg(mode))
        trainer.run()
        runs.append(trainer)
    comp, eager = runs
    assert comp.compiled.active and comp.compiled.whole is None and not eager.compiled.active
    assert comp.learner_steps == eager.learner_steps > 0
    for p, q in zip(comp._params, eager._params):
        assert torch.allclose(p, q, rtol=1e-9, atol=1e-11)
    assert torch.allclose(comp.history["return"], eager.history["return"], rtol=1e-9)


@pytest.mark.parametrize("limit, steps, terminal", [(None, 5, True), (3, 3, False)])
def test_trainer_learns_terminally_only_from_a_terminated_trial(limit, steps, terminal):
    """Greedy with a zero model gain, the toy's action is 1 a step: terminated at p = 5 (step
    5), or truncated first by a 3-step limit. After the end, a terminated learner's next step
    is the terminal TD update (``terminal``, learned from); a truncated one learns nothing
    across the jump (docs/architecture.md#how-a-trial-ends)."""
    overrides = ["env=gym", f"env.id={TOY}", "model=affine", "env.success_return=10",
                 "env.state=[{cos:0,sin:1},{obs:2}]", "population=1", "trials=2",
                 "approximator.counts=[5,5]", "model.network.counts=[3,3]",
                 "policy.exploration.enabled=false", "logger=none", "dtype=float64"]
    if limit:
        overrides.append(f"env.max_episode_steps={limit}")
    trainer, _ = build_run(make_cfg(*overrides))
    for _ in range(steps):
        assert not trainer.terminal.any()
        trainer.step()
    assert int(trainer.completed[0]) == 1
    assert bool(trainer.terminal[0]) is terminal and bool(trainer.has_prev[0]) is terminal
    if terminal:
        assert float(trainer.env.x[0, 1]) == 0.0                 # the next trial's start


def validate(*overrides: str) -> None:
    experiments.validate(make_cfg(*overrides))


def test_clear_errors_no_region_model_known_resume(tmp_path):
    with pytest.raises(ConfigError, match=r"env.state_low and env.state_high are required for "
                                          r"env.id=torch_ctrl_test/SpinnerUnbounded-v0"):
        validate("env=gym", f"env.id={TOY_INF}", "model=affine", "env.success_return=1")
    with pytest.raises(ConfigError, match=r"model.kind=known: plant torch_ctrl.systems.gym."
                                          r"GymPlant \(Pendulum-v1\) has no dynamics .*"
                                          r"model=affine is the one"):
        validate("env=gym", "env.id=Pendulum-v1")
    with pytest.raises(ConfigError, match=r"env.id is required|Missing mandatory value: env.id"):
        validate("env=gym", "model=affine")
    with pytest.raises(ConfigError, match=r"env.state\[1\]=\{'obs': 7\}"):
        validate("env=gym", "env.id=Pendulum-v1", "model=affine",
                 "env.state=[{cos:0,sin:1},{obs:7}]")
    ck = tmp_path / "checkpoint.pt"
    ck.write_bytes(b"")
    with pytest.raises(ConfigError, match=r"resume=.*cannot be resumed: a Gymnasium environment"):
        validate("env=gym", "env.id=Pendulum-v1", "model=affine", f"resume={ck}")
    validate("env=gym", "env.id=Pendulum-v1", "model=affine")         # the documented command


PRESET_RUNS = {"Pendulum-v1": "gym_pendulum", "MountainCarContinuous-v0": "gym_mountaincar",
               "dm_control/cartpole-swingup-v0": "dmc_cartpole_swingup",
               "dm_control/pendulum-swingup-v0": "dmc_pendulum_swingup"}


@pytest.mark.parametrize("env_id", sorted(presets()))   # dm_control: 2-3 s each (below)
def test_every_preset_id_runs_a_few_short_trials(env_id, tmp_path):
    """Each preset's experiment, 2 learners x 2 trials of 20 steps, through the ct task (the
    dm_control ids through shimmy, in .[dev]: issue 20's short run in CI of every preset id).
    A dm_control id's first one in a process imports dm_control (1-2 s); each of its 7 plants
    (validation, the run's population of 2 and its test copies) compiles the MuJoCo model
    (about 0.2 s)."""
    from torch_ctrl.experiments import ct
    cfg = make_cfg(f"experiment={PRESET_RUNS[env_id]}", "population=2", "trials=2",
                   "env.max_episode_steps=20", "logger=none", "trainer.compile=false")
    experiments.validate(cfg)
    summary = ct.run(cfg, tmp_path)
    assert summary["trials_run"] == 2 and summary["status"] == "ok"
    assert len(summary["return"]) == 2 and all(len(r) == 2 for r in summary["return"])
    assert all(v is not None and math.isfinite(v) for row in summary["return"] for v in row)


@pytest.mark.parametrize("env_id, dim, periodic, dt", [
    ("dm_control/cartpole-swingup-v0", 4, (False, True, False, False), 0.01),
    ("dm_control/pendulum-swingup-v0", 2, (True, False), 0.02)])
def test_dm_control_presets_state_map_region_and_dt(env_id, dim, periodic, dt):
    """The dict observation flattened in key order, the preset's state map and region over it,
    and DeepMind Control's own step (its control timestep: cartpole 0.01 s, pendulum 0.02 s)."""
    plant, preset = GymPlant(env_id), presets()[env_id]
    assert (plant.state_dim, plant.periodic, plant.action_dim) == (dim, periodic, 1)
    assert plant.dt == dt and plant.model == "affine" and plant.success_return == 800.0
    assert plant.state_low == pytest.approx(preset["state_low"])
    assert plant.state_high == pytest.approx(preset["state_high"])
    env = make_env(env_id)
    obs, _ = env.reset(seed=0)
    env.close()
    assert obs.shape == (plant.obs_dim,)
    x = plant.state(torch.as_tensor(obs))
    assert x.shape == (dim,) and torch.isfinite(x).all()
    j = periodic.index(True)
    assert -math.pi <= float(x[j]) <= math.pi


DMC_IMPORT = """
import logging, logging.config, sys

class RunStderr:            # a run's stderr as train.py's ConsoleLog: a wrapper, not a terminal
    def __init__(self, stream):
        self.stream = stream
    def write(self, text):
        return self.stream.write(text)
    def flush(self):
        self.stream.flush()
    def __getattr__(self, name):
        return getattr(self.stream, name)

logging.basicConfig(level=logging.INFO, stream=sys.stdout, format="LOG %(name)s %(message)s")
sys.stderr = RunStderr(sys.__stderr__)
from torch_ctrl.systems.gym import make_env
make_env("dm_control/pendulum-swingup-v0").close()
sys.stderr = sys.__stderr__                    # the run is over
print("absl", type(logging.getLogger("absl")).__name__, logging.getLogger("absl").level)
logging.config.dictConfig({"version": 1})      # what Hydra does at a sweep's next job
print("stderr still open", file=sys.stderr)
"""


def test_importing_dm_control_during_a_run_leaves_stderr_and_logging_as_they_were():
    """absl.logging (dm_control's) binds its handler to the ``sys.stderr`` of its import and
    closes that stream when the handler is closed, as every ``logging.config.dictConfig`` does
    (Hydra's, at each ``train.main()`` and sweep job): imported during a run, whose stderr is a
    wrapper, it closed the process's stderr (a sweep's second job lost its error line and
    exited 1; in the tests, a ``train.main()`` after a dmc validation closed pytest's capture
    file: "I/O operation on closed file"). A fresh process, since absl
    is imported once per process: stderr stays open, the absl logger is absl's own class at its
    own level (not set process-wide), and dm_control's INFO lines at import do not reach a
    root logger at INFO."""
    out = subprocess.run([sys.executable, "-c", DMC_IMPORT], capture_output=True, text=True,
                         cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "stderr still open" in out.stderr, out.stderr[-2000:]
    assert "absl ABSLLogger 0" in out.stdout, out.stdout
    assert "LOG absl" not in out.stdout, out.stdout
