"""Budgets in environment steps, evaluation during training and progress.csv (issue 34):
``trainer.env_steps``, ``eval.every``, ``eval.episodes``, ``best.pt``."""

import csv
import json
import sys

import pytest
import torch
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

import train
from tests.conftest import make_cfg
from torch_ctrl.experiments.ct import build_run
from torch_ctrl.io import load_checkpoint

PENDULUM = ["population=2", "env.trial_time=2.0", "logger.progress_every=0",
            "logger.figures=false"]


def rows(run_dir):
    with open(run_dir / "progress.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def scalars(run_dir, tag):
    acc = EventAccumulator(str(run_dir / "tb"), size_guidance={"scalars": 0})
    acc.Reload()
    return [(e.step, e.value) for e in acc.Scalars(tag)]


def test_a_step_budget_stops_at_its_steps_with_progress_and_evaluation_rows(tmp_path):
    summary = train.train(make_cfg(*PENDULUM, "trainer.env_steps=5000", "eval.every=1000"),
                          tmp_path)
    assert (summary["env_steps"], summary["env_steps_budget"], summary["trials"]) == (
        5000, 5000, None)
    assert summary["trials_run"] == 50                       # 2 s trials of 100 steps
    found = rows(tmp_path)
    evals = [r for r in found if r["kind"] == "eval"]
    assert [int(r["env_steps"]) for r in evals] == [1000, 2000, 3000, 4000, 5000]
    trials = [r for r in found if r["kind"] == "trial"]
    assert [int(r["trial"]) for r in trials] == list(range(1, 51))
    assert [int(r["env_steps"]) for r in trials] == list(range(100, 5001, 100))
    assert all(r["eval_t_up"] == "" and r["t_up"] != "" for r in trials)
    assert all(r["t_up"] == "" and r["eval_held_rate"] != "" for r in evals)
    # the last evaluation is the final test (the same greedy trial of the same weights)
    assert float(evals[-1]["eval_t_up"]) == pytest.approx(
        sum(summary["final_test_t_up"]) / 2, abs=1e-4)
    # TensorBoard: eval/ and env_steps/ against env steps, charts/ against the trial index
    assert [s for s, _ in scalars(tmp_path, "eval/held_rate")] == [1000, 2000, 3000, 4000, 5000]
    assert [s for s, _ in scalars(tmp_path, "env_steps/t_up")] == list(range(100, 5001, 100))
    assert scalars(tmp_path, "charts/env_steps")[-1] == (50, 5000.0)
    assert scalars(tmp_path, "eval/test_t_up")[0][0] == 5000
    best = load_checkpoint(tmp_path / "best.pt")["state"]
    assert best["trainer"]["hooks"]["eval"]["count"] >= 1
    assert summary["eval_best"]["evaluations"] == 5


def test_the_budget_counts_steps_per_learner_keeping_the_population_contract(tmp_path):
    """Learner 1 of a population of 2 with 300 steps is the population-1 run of seed 1 with
    300 steps (a budget summed over the population would give it 150)."""
    both, _ = build_run(make_cfg(*PENDULUM, "dtype=float64", "trainer.env_steps=300"))
    both.run()
    one, _ = build_run(make_cfg(*PENDULUM, "dtype=float64", "population=1", "seed=1",
                                "trainer.env_steps=300"))
    one.run()
    assert both.env_steps == one.env_steps == 300 and both.learner_steps == 600
    # as tests/ct/test_population.py compares: to float64 rounding of the batched sums
    assert torch.allclose(both.learner.value.weight[1], one.learner.value.weight[0], atol=1e-10)
    assert torch.allclose(both.history["return"][1, :3], one.history["return"][0, :3],
                          atol=1e-10)
    assert not torch.allclose(both.learner.value.weight[0], both.learner.value.weight[1])


def test_evaluating_leaves_the_training_as_it_was(tmp_path):
    plain = train.train(make_cfg(*PENDULUM, "dtype=float64", "trials=4"), tmp_path / "a")
    evaluated = train.train(make_cfg(*PENDULUM, "dtype=float64", "trials=4", "eval.every=1",
                                     "eval.episodes=2"), tmp_path / "b")
    for key in ("t_up", "final_test_t_up", "final_test_return", "test_t_up"):
        assert plain[key] == evaluated[key]
    a = load_checkpoint(tmp_path / "a" / "checkpoint.pt")["state"]["trainer"]
    b = load_checkpoint(tmp_path / "b" / "checkpoint.pt")["state"]["trainer"]
    torch.testing.assert_close(a["value"], b["value"], rtol=0, atol=0)
    torch.testing.assert_close(a["learner"]["traces"], b["learner"]["traces"], rtol=0, atol=0)
    evals = [r for r in rows(tmp_path / "b") if r["kind"] == "eval"]
    assert [r["trial"] for r in evals] == ["1", "2", "3", "4"]
    assert [s for s, _ in scalars(tmp_path / "b", "eval/t_up")] == [1, 2, 3, 4]


def test_a_step_budget_resumes_exactly_with_its_evaluations_and_rows(tmp_path):
    """Run 1,000 of 2,000 steps, resume to 2,000 (in the same directory): the weights, the
    history, the best score and progress.csv are the uninterrupted run's."""
    args = (*PENDULUM, "dtype=float64", "eval.every=400")
    whole = train.train(make_cfg(*args, "trainer.env_steps=2000"), tmp_path / "whole")
    train.train(make_cfg(*args, "trainer.env_steps=1000"), tmp_path / "part")
    resumed = train.train(make_cfg(*args, "trainer.env_steps=2000",
                                   f"resume={tmp_path / 'part' / 'checkpoint.pt'}"),
                          tmp_path / "part")
    assert resumed["t_up"] == whole["t_up"] and resumed["env_steps"] == 2000
    assert resumed["eval_best"] == whole["eval_best"]
    strip = lambda rs: [{k: v for k, v in r.items() if k != "wall_s"} for r in rs]  # noqa: E731
    assert strip(rows(tmp_path / "part")) == strip(rows(tmp_path / "whole"))
    a = load_checkpoint(tmp_path / "whole" / "checkpoint.pt")["state"]["trainer"]["value"]
    b = load_checkpoint(tmp_path / "part" / "checkpoint.pt")["state"]["trainer"]["value"]
    torch.testing.assert_close(a, b, rtol=0, atol=0)


def test_a_gymnasium_step_budget_stops_at_its_steps(tmp_path):
    pytest.importorskip("gymnasium")
    summary = train.train(make_cfg("experiment=gym_pendulum", "population=2",
                                   "trainer.env_steps=1000", "eval.every=500",
                                   "logger.progress_every=0", "logger.figures=false"), tmp_path)
    assert summary["env_steps"] == 1000 and summary["trials_run"] == 5   # 200-step episodes
    assert [r["env_steps"] for r in rows(tmp_path) if r["kind"] == "eval"] == ["500", "1000"]
    assert json.loads((tmp_path / "summary.json").read_text())["env_steps"] == 1000


def cli(monkeypatch, capsys, run_dir, *args):
    """``python train.py *args`` in-process: (exit code, stderr)."""
    monkeypatch.setattr(sys, "argv", ["train.py", *PENDULUM, *args, f"hydra.run.dir={run_dir}",
                                      "hydra/job_logging=disabled",
                                      "hydra/hydra_logging=disabled"])
    try:
        train.main()
        code = 0
    except SystemExit as exc:
        code = exc.code
    return code, capsys.readouterr().err


@pytest.mark.parametrize("args, said", [
    (["trials=4", "trainer.env_steps=500"],
     "trainer.env_steps=500 and trials=4 both bound the run: give one of them"),
    (["trainer.env_steps=0"], "trainer.env_steps=0 is invalid"),
    (["eval.every=0"], "eval.every=0 is invalid"),
    (["eval.episodes=3"], "eval.episodes=3: no evaluation runs without eval.every"),
    (["trainer.env_steps=500", "policy.exploration.schedule=linear_decay"],
     "policy.exploration.schedule=linear_decay decays over the run's trials"),
])
def test_bad_budgets_and_evaluations_exit_2_in_one_line(monkeypatch, capsys, tmp_path, args,
                                                        said):
    code, err = cli(monkeypatch, capsys, tmp_path, *args)
    assert code == 2 and said in err and len(err.strip().splitlines()) == 1, err


def test_a_resume_keeps_its_kind_of_bound_and_its_steps(monkeypatch, capsys, tmp_path):
    assert cli(monkeypatch, capsys, tmp_path / "a", "trainer.env_steps=300")[0] == 0
    checkpoint = tmp_path / "a" / "checkpoint.pt"
    code, err = cli(monkeypatch, capsys, tmp_path / "b", f"resume={checkpoint}")
    assert code == 2 and "was bounded by trainer.env_steps=300, this command by trials" in err
    code, err = cli(monkeypatch, capsys, tmp_path / "b", "trainer.env_steps=200",
                    f"resume={checkpoint}")
    assert code == 2 and "trainer.env_steps=200 is below the 300 environment steps" in err
