"""``learner=fvi`` runs of the ``ct`` task (``experiments._fvi``): the population contract, exact
resumes (in-process, from a run's checkpoint, after SIGKILL), SIGTERM, the end-of-training test
in summary.json (FVI and TD), and the config refusals."""

from __future__ import annotations

import copy
import json
import shlex
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import pytest
import torch

from tests.conftest import CONF, make_cfg
from tests.test_interrupt import start, wait_for_line
from torch_ctrl import experiments
from torch_ctrl.errors import CheckpointError, CheckpointMismatchError, ConfigError
from torch_ctrl.experiments import _fvi
from torch_ctrl.io import load_checkpoint
from torch_ctrl.systems.plant import ODEPlant

ROOT = Path(CONF).parent
# tiny and exact: 2 iterations of 128 states, 4-step targets, one epoch, 2 s greedy tests
TINY = ["experiment=pendulum_fvi", "dtype=float64", "env.trial_time=2.0",
        "approximator.hidden=[16]", "learner.samples=128", "learner.horizon=4",
        "learner.epochs=1", "learner.batch=64", "learner.iterations=2",
        "logger.figures=false", "logger.tensorboard=false", "logger.progress_every=0"]
# every part of the sampler: uniform, near the goal, greedy roll-outs of the value
ROLLOUTS = ["learner.states=rollouts", "learner.rollout_steps=4", "learner.goal_fraction=0.25",
            "learner.rollout_fraction=0.25"]
WALL_CLOCK = {"train_s", "test_s", "wall_s"}
PER_LEARNER = ("final_test_t_up", "final_test_return", "final_held")


def comparable(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in WALL_CLOCK}


def trainer_state(run_dir: Path) -> dict:
    return load_checkpoint(run_dir / "checkpoint.pt")["state"]["trainer"]


def assert_same_training(a: dict, b: dict) -> None:
    """Two checkpoints' trainer states hold bit-equal values, frozen copies and histories."""
    for part in ("value", "frozen_value"):
        assert a[part].keys() == b[part].keys()
        for key, w in a[part].items():
            assert torch.equal(b[part][key], w), (part, key)
    assert a["history"].keys() == b["history"].keys()
    for name, h in a["history"].items():
        assert torch.equal(b["history"][name].nan_to_num(-1), h.nan_to_num(-1)), name
    assert a["completed"] == b["completed"]


# ---- 4. the population contract ---------------------------------------------------------------

def test_learner_i_of_a_population_equals_a_single_run_with_seed_s_plus_i(tmp_path):
    batch = experiments.run(make_cfg(*TINY, *ROLLOUTS, "population=3", "seed=5"),
                            tmp_path / "batch")
    batch_state = trainer_state(tmp_path / "batch")
    for i in range(3):
        single = experiments.run(make_cfg(*TINY, *ROLLOUTS, "population=1", f"seed={5 + i}"),
                                 tmp_path / f"single{i}")
        single_state = trainer_state(tmp_path / f"single{i}")
        for key, w in single_state["value"].items():
            b = batch_state["value"][key]
            if b.shape[:1] == (3,) and w.shape[:1] == (1,):       # a parameter per learner
                assert torch.allclose(b[i], w[0], atol=1e-10, rtol=0), (i, key)
            else:                                               # the goal, the scaling
                assert torch.equal(b, w), key
        for name, h in single_state["history"].items():
            assert torch.allclose(batch_state["history"][name][i], h[0], atol=1e-10, rtol=0,
                                  equal_nan=True), (i, name)
        for key in PER_LEARNER:
            assert batch[key][i] == single[key][0], (i, key)
    # the learners really differ (the comparison above could fail)
    assert batch["final_test_return"][0] != batch["final_test_return"][1]
    last = [v for k, v in batch_state["value"].items() if k.startswith("factor.biases")][-1]
    assert not torch.allclose(last[0], last[1])


# ---- 5. resumes -------------------------------------------------------------------------------

def continued_after(cfg, k: int):
    """The run of ``cfg`` and a fresh one loaded with its trainer's state and generators taken
    after iteration ``k`` (0-based), run to the end: ``(uninterrupted, continued)``."""
    saved = {}

    def grab(trainer, i):
        if i == k:
            saved["trainer"] = copy.deepcopy(trainer.state_dict())
            saved["gens"] = [g.get_state() for g in gens]

    trainer, gens, _ = _fvi.build_run(cfg)
    trainer.register("post_iteration", grab)
    trainer.run()
    fresh, fresh_gens, _ = _fvi.build_run(cfg)
    fresh.load_state_dict(saved["trainer"])
    for g, s in zip(fresh_gens, saved["gens"]):
        g.set_state(s)
    return trainer, fresh


def test_a_state_taken_after_an_iteration_continues_exactly():
    """In-process: the trainer's state and the generators after iteration 2 of 3 (with a
    running-average frozen value, Adam's moments and roll-out states that depend on the value),
    loaded into a fresh run, end bit-equal to the uninterrupted run."""
    cfg = make_cfg(*TINY, *ROLLOUTS, "population=2", "learner.iterations=3",
                   "learner.polyak=0.5")
    trainer, fresh = continued_after(cfg, 1)  # V' = (V_0 + V_1) / 2: not the start's copy of V_0
    assert fresh.completed == 2
    fresh.run()
    assert fresh.completed == 3
    assert_same_training(trainer.state_dict(), fresh.state_dict())
    # the frozen value is not the value (polyak < 1): its state mattered
    assert not torch.equal(trainer.frozen_value.factor.biases[-1], trainer.value.factor.biases[-1])


def test_resume_from_a_shorter_runs_checkpoint_equals_the_uninterrupted_run(tmp_path):
    """``learner.iterations`` may differ on resume: 2 iterations, resumed to 3, end as a 3-iteration
    run, checkpoint and summary; a key that may not differ is refused with the resume hint."""
    args = [*TINY, "population=2", "logger.checkpoint_every=1"]
    full = experiments.run(make_cfg(*args, "learner.iterations=3"), tmp_path / "full")
    experiments.run(make_cfg(*args, "learner.iterations=2"), tmp_path / "half")
    ck = tmp_path / "half" / "checkpoint.pt"
    assert trainer_state(tmp_path / "half")["completed"] == 2
    resumed = experiments.run(make_cfg(*args, "learner.iterations=3", f"resume={ck}"),
                              tmp_path / "resumed")
    assert resumed["status"] == "ok" and resumed["iterations_run"] == 3
    assert comparable(resumed) == comparable(full)
    assert_same_training(trainer_state(tmp_path / "full"), trainer_state(tmp_path / "resumed"))
    with pytest.raises(CheckpointMismatchError, match="learner.lam"):
        experiments.run(make_cfg(*args, "learner.iterations=3", "learner.lam=0.5",
                                 f"resume={ck}"), tmp_path / "mismatch")


def killed_fvi_run_resumes_exactly(args: list[str], tmp_path: Path, iterations: int) -> int:
    """``python train.py *args`` killed with SIGKILL after its second periodic checkpoint,
    resumed from its last checkpoint, ends as the uninterrupted run; returns the iterations the
    killed run had completed."""
    full = experiments.run(make_cfg(*args), tmp_path / "full")
    killed = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "train.py", *args, "trainer.compile=false",
                             f"hydra.run.dir={killed}"], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ck, completed, deadline = killed / "checkpoint.pt", 0, time.time() + 60
    while completed < 2 and time.time() < deadline and proc.poll() is None:
        time.sleep(0.02)
        if ck.is_file():
            try:
                completed = load_checkpoint(ck)["state"]["trainer"]["completed"]
            except CheckpointError:
                pass                                 # caught between write and rename: retry
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    at_kill = load_checkpoint(ck)["state"]["trainer"]["completed"]
    assert 2 <= at_kill < iterations, at_kill          # killed mid-run, after some checkpoints
    assert not (killed / "summary.json").exists()
    resumed = experiments.run(make_cfg(*args, f"resume={ck}"), tmp_path / "resumed")
    assert comparable(resumed) == comparable(full)
    assert_same_training(trainer_state(tmp_path / "full"), trainer_state(tmp_path / "resumed"))
    return at_kill


@pytest.mark.slow
def test_a_run_killed_with_sigkill_resumes_exactly(tmp_path):
    iterations = 20                    # ~80 ms each: the kill lands mid-run
    args = [*TINY, "population=1", f"learner.iterations={iterations}", "learner.samples=2048",
            "learner.horizon=10", "learner.epochs=2", "learner.test_every=0",
            "logger.checkpoint_every=1"]
    killed_fvi_run_resumes_exactly(args, tmp_path, iterations)


# ---- 6. SIGTERM -------------------------------------------------------------------------------

SIGTERM_RUN = ["experiment=pendulum_fvi", "population=1", "dtype=float64",
               "env.trial_time=1.0", "approximator.hidden=[16]", "learner.iterations=300",
               "learner.samples=256", "learner.horizon=5", "learner.epochs=1",
               "learner.batch=64", "learner.test_every=0", "logger.figures=false",
               "logger.tensorboard=false", "trainer.compile=false"]


def test_sigterm_after_the_first_iteration_keeps_the_run(tmp_path):
    run = tmp_path / "interrupted"
    proc = start(SIGTERM_RUN, run)
    wait_for_line(proc, run / "train.log", "iteration    1/300")
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=90)
    assert proc.returncode == 143, err
    assert "Traceback" not in err
    summary = json.loads((run / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["interrupted_by"] == "SIGTERM"
    done = summary["iterations_run"]
    assert 1 <= done < 300
    assert len(summary["final_held"]) == 1 and len(summary["final_test_t_up"]) == 1
    state = trainer_state(run)                                  # it exists and loads
    assert state["completed"] == done
    assert out.strip().splitlines()[-1].startswith("final_held_rate")
    assert f"(interrupted after {done}/300 iterations)" in out
    line = next(x for x in err.splitlines() if x.startswith("interrupted by SIGTERM"))
    command = shlex.split(line.split("resume with: ", 1)[1])
    assert command[:2] == ["python", "train.py"]
    assert command[-1] == f"resume={run}/checkpoint.pt"
    # the checkpoint is a consistent state: one more iteration from it equals a fresh run of
    # done + 1 iterations (learner.iterations may differ on resume)
    more = [a for a in command[2:] if not a.startswith("learner.iterations=")]
    experiments.run(make_cfg(*more, f"learner.iterations={done + 1}"), tmp_path / "resumed")
    experiments.run(make_cfg(*SIGTERM_RUN, f"learner.iterations={done + 1}"), tmp_path / "fresh")
    a, b = trainer_state(tmp_path / "fresh"), trainer_state(tmp_path / "resumed")
    for key, w in a["value"].items():
        assert torch.equal(b["value"][key], w), key
    for name in ("fit_loss", "target_mean"):     # the resumed history keeps the checkpoint's
        got, want = b["history"][name], a["history"][name]          # 300 columns: NaN after
        assert torch.equal(got[:, :done + 1], want) and bool(got[:, done + 1:].isnan().all())


# ---- 7. the end-of-training test in summary.json -----------------------------------------------

def check_final_test_keys(summary: dict, P: int) -> None:
    held = summary["final_held"]
    assert isinstance(held, list) and len(held) == P and all(type(h) is bool for h in held)
    assert 0.0 <= summary["final_held_rate"] <= 1.0
    assert summary["final_held_rate"] == sum(held) / P
    assert summary["final_goal_name"] == "t_up"
    assert len(summary["final_test_t_up"]) == P and len(summary["final_test_return"]) == P
    for t_up, h in zip(summary["final_test_t_up"], held):
        assert 0.0 <= t_up
        if t_up < 0.75 * 2.0:                    # held needs 15 of 20 s up: of 2 s here, 1.5
            assert not h


def test_fvi_summary_has_the_final_test_and_the_result_line_leads_with_it(tmp_path, capsys):
    summary = experiments.run(make_cfg(*TINY, "population=2"), tmp_path)
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("final_held_rate ")
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk == json.loads(json.dumps(summary))
    check_final_test_keys(on_disk, 2)
    assert on_disk["learner"] == "fvi" and on_disk["status"] == "ok"
    assert on_disk["objective"] == on_disk["final_held_rate"]
    # the final test is the greedy test of the trained value: the one after the last iteration
    h = trainer_state(tmp_path)["history"]
    assert on_disk["final_test_t_up"] == [round(v, 4) for v in h["t_up"][:, -1].tolist()]
    assert on_disk["final_test_return"] == [round(v, 4) for v in h["return"][:, -1].tolist()]
    assert on_disk["held_per_iteration"][-1] == on_disk["final_held_rate"]
    assert len(on_disk["held_per_iteration"]) == 2
    assert f"({sum(on_disk['final_held'])}/2 final tests hold)" in last


def test_td_summary_has_the_final_test_and_the_result_line_leads_with_it(tmp_path, capsys):
    summary = experiments.run(make_cfg("population=2", "trials=1", "env.trial_time=2.0",
                                       "logger.figures=false", "logger.tensorboard=false",
                                       "logger.progress_every=0"), tmp_path)
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("final_held_rate ")
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    check_final_test_keys(on_disk, 2)
    assert on_disk == json.loads(json.dumps(summary))


# ---- 8. config refusals -----------------------------------------------------------------------

@dataclass(frozen=True)
class NoGoalSpring(ODEPlant):
    """docs/plants.md's mass-spring-damper, without a ``goal_state``."""

    u_max: float = 2.0
    dt: float = 0.05
    trial_time: float = 1.0
    success_time: float = 0.5

    state_dim: ClassVar[int] = 2
    action_dim: ClassVar[int] = 1
    periodic: ClassVar[tuple[bool, ...]] = (False, False)
    labels: ClassVar[tuple[str, ...]] = ("x [m]", "v [m/s]")
    RULES: ClassVar[dict] = {**ODEPlant.RULES, "u_max": "positive"}

    @property
    def state_low(self) -> list[float]:
        return [-2.0, -2.0]

    @property
    def state_high(self) -> list[float]:
        return [2.0, 2.0]

    def f(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        return torch.stack([x[..., 1], u[..., 0] - x[..., 0] - 0.5 * x[..., 1]], dim=-1)

    def reward(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        return -(x[..., 0] / 2.0) ** 2

    def initial_state(self, generator: torch.Generator | None) -> torch.Tensor:
        return torch.tensor([1.5, 0.0], dtype=torch.float64)

    def failed(self, x: torch.Tensor) -> torch.Tensor:
        return x[..., 0].abs() > 2.0

    def goal(self, x: torch.Tensor) -> torch.Tensor:
        return x[..., 0].abs() < 0.2


NO_GOAL = ["learner=fvi", "env=custom", f"env._target_={__name__}.NoGoalSpring"]


def test_the_tiny_config_is_accepted():
    """The refusals below are the keys' doing: the config they change validates."""
    experiments.validate(make_cfg(*TINY))
    experiments.validate(make_cfg(*TINY, *ROLLOUTS))


@pytest.mark.parametrize("overrides, match", [
    (["learner.lam=1.5"], r"learner\.lam=1\.5 is invalid"),
    (["learner.goal_fraction=0.7", "learner.states=rollouts", "learner.rollout_fraction=0.5"],
     r"learner\.goal_fraction=0\.7 \+ learner\.rollout_fraction=0\.5 exceed 1"),
    (["policy.exploration={enabled:true,sigma_0:0.5}"],
     r"policy\.exploration: learner=fvi acts greedily"),
    (["model=affine"], r"model\.kind='affine' is invalid: must be known \(the plant's own f\) "
                       r"or fitted"),
    (["learner.horizon=0"], r"learner\.horizon"),
    (["learner.polyak=0"], r"learner\.polyak"),
    (["learner.states=grid"], r"learner\.states"),
    (["monitor=som"], r"monitor=som .*learner=fvi has none"),
], ids=["lam", "fractions", "exploration", "affine_model", "horizon", "polyak", "states",
        "monitor"])
def test_fvi_refuses(overrides, match):
    with pytest.raises(ConfigError, match=match):
        experiments.validate(make_cfg(*TINY, *overrides))


def test_goal_peaked_on_a_plant_without_goal_state_is_refused():
    with pytest.raises(ConfigError, match=r"approximator=goal_peaked .*goal_state.*"
                                          r"NoGoalSpring"):
        experiments.validate(make_cfg(*NO_GOAL, "approximator=goal_peaked"))


def test_fvi_with_an_mlp_value_runs_on_a_plant_without_goal_state(tmp_path):
    cfg = make_cfg(*NO_GOAL, "approximator=mlp", "approximator.hidden=[8]",
                   "learner.iterations=1", "learner.samples=64", "learner.horizon=3",
                   "learner.epochs=1", "learner.batch=64", "logger.figures=false",
                   "logger.tensorboard=false", "logger.progress_every=0")
    experiments.validate(cfg)                   # accepted: the refusal above names mlp as the way
    summary = experiments.run(cfg, tmp_path)
    assert summary["status"] == "ok"
