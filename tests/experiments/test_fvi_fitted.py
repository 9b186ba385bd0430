"""``learner=fvi model=fitted``: fitted value iteration on a model fitted to the learners' own
transitions (experiments/_fvi.py, trainers/experience.py): the population contract, an exact
resume (buffer, model and optimizers in the state), the environment-step budget, the summary's
keys, the refusals, and learning the pendulum from its own trials."""

from __future__ import annotations

import pytest
import torch

from tests.conftest import make_cfg
from tests.experiments.test_fvi_run import continued_after
from torch_ctrl import experiments
from torch_ctrl.errors import ConfigError
from torch_ctrl.experiments import _fvi
from torch_ctrl.io import load_checkpoint

TINY = ["learner=fvi", "model=fitted", "dtype=float64", "env.trial_time=1.0",
        "approximator.hidden=[16]", "learner.samples=128", "learner.horizon=4",
        "learner.epochs=1", "learner.batch=64", "learner.iterations=2",
        "model.members=2", "model.hidden=[8]", "model.fit_steps=5", "model.batch=32",
        "logger.figures=false", "logger.tensorboard=false", "logger.progress_every=0"]


# the cart-pole's trials end at different steps (strong exploration, a short track: each
# learner's carts leave it at their own times, steps 89, 151, ... and 79, 159, ...)
CARTPOLE = ["env=cartpole", "env.trial_time=3.0", "env.track=0.2", "model.act_noise=3.0"]


@pytest.mark.parametrize("plant", [[], CARTPOLE], ids=["pendulum", "cartpole"])
def test_learner_i_of_a_fitted_population_equals_a_single_run_with_seed_s_plus_i(plant):
    batch, _, _ = _fvi.build_run(make_cfg(*TINY, *plant, "population=2", "seed=3"))
    batch.run()
    b = batch.state_dict()
    single, _, _ = _fvi.build_run(make_cfg(*TINY, *plant, "population=1", "seed=4"))
    single.run()
    s = single.state_dict()
    for key, w in s["value"].items():
        if w.shape[:1] == (1,) and b["value"][key].shape[:1] == (2,):
            assert torch.allclose(b["value"][key][1], w[0], atol=1e-10, rtol=0), key
    E = 2                                                   # members per learner
    for key, w in s["experience"]["model"]["network"].items():
        if key not in ("centre", "half_range"):
            assert torch.allclose(b["experience"]["model"]["network"][key][E:], w,
                                  atol=1e-10, rtol=0), key
    assert torch.equal(b["experience"]["buffer"]["data"]["x"][1],
                       s["experience"]["buffer"]["data"]["x"][0])
    for name, h in s["history"].items():
        assert torch.allclose(b["history"][name][1], h[0], atol=1e-10, rtol=0,
                              equal_nan=True), name
    assert not torch.equal(b["experience"]["buffer"]["data"]["x"][0],
                           b["experience"]["buffer"]["data"]["x"][1])   # they differ
    assert b["experience"]["env_steps"] == s["experience"]["env_steps"]


def test_a_fitted_run_taken_after_an_iteration_continues_exactly():
    trainer, fresh = continued_after(make_cfg(*TINY, "population=2", "learner.iterations=3"), 0)
    fresh.run()
    a, b = trainer.state_dict(), fresh.state_dict()
    for key, w in a["value"].items():
        assert torch.equal(b["value"][key], w), key
    for key, w in a["experience"]["model"]["network"].items():
        assert torch.equal(b["experience"]["model"]["network"][key], w), key
    assert torch.equal(a["experience"]["buffer"]["data"]["x"],
                       b["experience"]["buffer"]["data"]["x"])
    act = trainer.plant.longest_trial_steps          # one trial's length each time (100)
    assert a["experience"]["env_steps"] == b["experience"]["env_steps"] == 3 * act


def test_acting_stops_at_the_env_step_budget_and_the_summary_says_so(tmp_path):
    # 100 steps each time (the pendulum's 1 s trial and its 1 s penalty phase), once per
    # iteration: the budget of 170 cuts the second, the third acts no more; the run still
    # plans to its 3 iterations
    summary = experiments.run(make_cfg(*TINY, "population=2", "learner.iterations=3",
                                       "trainer.env_steps=170"), tmp_path)
    assert summary["model"] == "fitted"
    assert summary["env_steps"] == 170 and summary["env_steps_budget"] == 170
    assert summary["env_trials"] == 2 and summary["iterations_run"] == 3
    assert len(summary["final_model_error"]) == 2
    assert all(e is not None and e >= 0 for e in summary["final_model_error"])
    assert "final_test_return" in summary


@pytest.mark.parametrize("overrides, match", [
    (["model.holdout=1"], "model.holdout"),
    (["model.integrator=leapfrog"], "model.integrator"),
    (["model.reward=maybe"], "model.reward"),
    (["model.buffer_fraction=0.9", "learner.goal_fraction=0.2"], "model.buffer_fraction"),
    (["model.members=0"], "model.members"),
])
def test_fitted_refuses(overrides, match):
    with pytest.raises(ConfigError, match=match):
        experiments.validate(make_cfg(*TINY, *overrides))


@pytest.mark.learning
def test_the_pendulum_is_learned_from_its_own_trials():
    """No model given: 2 learners, a 20 s trial each per iteration, 5 iterations (100 s of
    interaction): both final tests hold."""
    cfg = make_cfg("learner=fvi", "model=fitted", "population=2", "env.omega_max=7",
                   "learner.iterations=5", "learner.samples=2048", "learner.test_every=0",
                   "logger.figures=false", "logger.tensorboard=false", "logger.progress_every=0")
    trainer, _, _ = _fvi.build_run(cfg)
    trainer.run()
    results = trainer.run_test(trainer.completed - 1)
    assert results["held"].tolist() == [1.0, 1.0], results


def test_a_fitted_run_resumed_from_its_checkpoint_file_equals_the_uninterrupted_run(tmp_path):
    """Through checkpoint.pt (the buffer saved to its filled slots, the model, the reward
    model of a Gymnasium plant, the optimizers): 2 iterations resumed to 3 end as a 3-iteration
    run."""
    args = [*[a for a in TINY if not a.startswith("env.")], "env=gym", "env.id=Pendulum-v1",
            "approximator=mlp", "population=2",
            "model.act_steps=40", "env.test_episodes=1", "logger.checkpoint_every=1"]
    full = experiments.run(make_cfg(*args, "learner.iterations=3"), tmp_path / "full")
    experiments.run(make_cfg(*args, "learner.iterations=2"), tmp_path / "half")
    ck = tmp_path / "half" / "checkpoint.pt"
    resumed = experiments.run(make_cfg(*args, "learner.iterations=3", f"resume={ck}"),
                              tmp_path / "resumed")
    assert resumed["env_steps"] == full["env_steps"] == 120
    for key in ("final_test_return", "final_model_error", "final_held"):
        assert resumed[key] == full[key], key
    a, b = (load_checkpoint(tmp_path / d / "checkpoint.pt")["state"]["trainer"]
            for d in ("full", "resumed"))
    assert b["experience"]["reward"] is not None                 # a fitted reward was saved
    for part in ("model", "reward"):
        for key, w in a["experience"][part]["network"].items():
            assert torch.equal(b["experience"][part]["network"][key], w), (part, key)
    for key, w in a["value"].items():
        assert torch.equal(b["value"][key], w), key


@pytest.mark.slow
def test_a_fitted_run_killed_with_sigkill_resumes_exactly(tmp_path):
    from tests.experiments.test_fvi_run import killed_fvi_run_resumes_exactly
    iterations = 20
    args = [*TINY, "population=1", f"learner.iterations={iterations}", "learner.samples=2048",
            "learner.horizon=10", "learner.test_every=0", "logger.checkpoint_every=1"]
    killed_fvi_run_resumes_exactly(args, tmp_path, iterations)


def test_the_export_refuses_a_fitted_model_in_one_message(tmp_path):
    from omegaconf import OmegaConf

    from torch_ctrl.export import export_ct
    cfg = make_cfg(*TINY, "population=1")
    experiments.run(cfg, tmp_path)
    (tmp_path / ".hydra").mkdir()
    OmegaConf.save(cfg, tmp_path / ".hydra" / "config.yaml")     # as train.py leaves it
    with pytest.raises(ConfigError, match="model=fitted run .* is not exported yet"):
        export_ct(tmp_path / "checkpoint.pt", 0)


def test_progress_csv_has_a_row_per_iteration_and_a_resume_continues_it(tmp_path):
    import csv
    args = [*TINY, "population=2", "logger.checkpoint_every=1"]
    experiments.run(make_cfg(*args, "learner.iterations=2"), tmp_path)
    experiments.run(make_cfg(*args, "learner.iterations=3",
                             f"resume={tmp_path / 'checkpoint.pt'}"), tmp_path)
    with open(tmp_path / "progress.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["iteration"]) for r in rows] == [1, 2, 3]
    assert [int(r["env_steps"]) for r in rows] == [100, 200, 300]   # one act of 100 each
    assert all(float(r["model_error"]) >= 0 for r in rows)
    assert rows[-1]["held_rate"] != "" and rows[-1]["test_t_up"] != ""


def test_absorbing_failures_is_refused_where_the_plant_has_no_failed():
    with pytest.raises(ConfigError, match="learner.failures=absorb ends roll-outs"):
        experiments.validate(make_cfg("env=gym", "env.id=Pendulum-v1", "learner=fvi",
                                      "model=fitted", "approximator=mlp",
                                      "learner.failures=absorb"))
