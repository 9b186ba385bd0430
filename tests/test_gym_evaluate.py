"""A Gymnasium-trained checkpoint (Pendulum-v1, DeepMind Control's cart-pole) evaluated,
exported and replayed from the documented commands: the evaluation repeats the run's own test,
the exported controller, run on the environment for an episode, earns the evaluation's return,
and the replay is a GIF of a readable size."""

from __future__ import annotations

import json
import math
import sys

import pytest
import torch
from PIL import Image

from torch_ctrl.export import main as export_main
from torch_ctrl.systems.gym import TEST_SEED, make_env
from train import main as main_of_train

CASES = {
    "pendulum": ("experiment=gym_pendulum", "Pendulum-v1", 100, []),
    "cartpole": ("experiment=dmc_cartpole_swingup", "dm_control/cartpole-swingup-v0", 100,
                 ["approximator.counts=[3,7,3,7]", "model.network.counts=[3,3,3,3]",
                  "init.grid_points=5", "init.iterations=2"]),
}


def _train_py(*args: str) -> None:
    """``python train.py ARGS`` in-process (Hydra parses ``sys.argv``)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sys, "argv", ["train.py", *args, "hydra/job_logging=disabled",
                                 "hydra/hydra_logging=disabled"])
        main_of_train()


def _episode(program, env_id: str, steps: int) -> float:
    """The return of one episode of ``program`` on ``env_id`` from the test start (the reset
    seed of the run's test trial), as a user runs it: observation in, action out."""
    env = make_env(env_id, steps)
    obs, _ = env.reset(seed=TEST_SEED)
    total, done = 0.0, False
    while not done:
        action = program(torch.as_tensor(obs)).numpy()
        obs, reward, terminated, truncated, _ = env.step(action)
        total += float(reward)
        done = terminated or truncated
    env.close()
    return total


@pytest.fixture(scope="module", params=sorted(CASES))
def gym_run(request, tmp_path_factory):
    """A trained run of 2 learners, 2 short episodes each (float64), and its evaluation."""
    if request.param == "cartpole":
        pytest.importorskip("shimmy")
    experiment, env_id, steps, extra = CASES[request.param]
    root = tmp_path_factory.mktemp(request.param)
    run, ev = root / "run", root / "evaluate"
    _train_py(experiment, "population=2", "trials=2", f"env.max_episode_steps={steps}",
              "dtype=float64", "logger.tensorboard=false", *extra, f"hydra.run.dir={run}")
    _train_py("experiment=evaluate", f"evaluate.checkpoint={run / 'checkpoint.pt'}",
              f"hydra.run.dir={ev}")
    return env_id, steps, run, ev


def test_the_evaluation_repeats_the_runs_own_test(gym_run):
    _, _, run, ev = gym_run
    trained = json.loads((run / "summary.json").read_text())
    summary = json.loads((ev / "summary.json").read_text())
    assert summary["of"] == "ct" and summary["goal"] == "return"
    assert summary["trials"][0]["return"] == trained["test_return"]
    assert summary["return_mean"] == pytest.approx(sum(trained["test_return"]) / 2)
    assert summary["episodes"] == 2 and summary["trials_trained"] == 2
    for name in ("value_function", "test_trial", "test_action"):
        assert (ev / "figures" / f"{name}.png").is_file()
    log = (ev / "train.log").read_text()           # the evaluation trains nothing
    assert "evaluated " in log and "compil" not in log and "resume" not in log


def test_the_exported_controller_earns_the_evaluations_return(gym_run, tmp_path, capsys):
    env_id, steps, _, ev = gym_run
    summary = json.loads((ev / "summary.json").read_text())
    for learner in (0, 1):
        out = tmp_path / f"controller{learner}.pt"
        export_main([summary["checkpoint"], str(out), "--learner", str(learner)])
        program = torch.jit.load(str(out))
        earned = _episode(program, env_id, steps)
        # the run keeps an angle unwrapped along a trial, the program takes it from atan2:
        # the same state up to rounding
        assert math.isclose(earned, summary["trials"][0]["return"][learner], rel_tol=1e-9,
                            abs_tol=1e-9), (learner, earned)
    assert "compiling" not in capsys.readouterr().out


def test_the_replay_is_a_gif_of_a_readable_size(gym_run):
    _, steps, _, ev = gym_run
    summary = json.loads((ev / "summary.json").read_text())
    with Image.open(summary["gif"]) as gif:
        assert min(gif.size) >= 300 and max(gif.size) >= 480
        assert gif.n_frames >= 2
