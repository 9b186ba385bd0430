"""Presets compose and validate; bad values fail naming the key; a tiny run writes its outputs."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

import train
from torch_ctrl import experiments
from torch_ctrl.errors import ConfigError

CONF = str(Path(__file__).resolve().parents[2] / "conf")
PRESETS = ["random_walk_td0", "random_walk_q", "random_walk_watkins", "random_walk_control",
           "random_walk_mc", "random_walk_dyna_q", "random_walk_q_kohen"]
TINY = ["population=3", "trials=20", "logger.progress_every=0"]


def _compose(*overrides):
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        return compose("config", overrides=list(overrides))


@pytest.mark.parametrize("preset", PRESETS)
def test_presets_compose_and_validate(preset):
    cfg = _compose(f"experiment={preset}")
    assert experiments.validate(cfg).__name__.endswith("random_walk")
    assert cfg.trials == 1000 and cfg.population == 100
    assert "approximator" not in cfg and "model" not in cfg


def test_presets_carry_the_thesis_parameters():
    td0 = _compose("experiment=random_walk_td0").learner
    q = _compose("experiment=random_walk_q").learner
    w = _compose("experiment=random_walk_watkins")
    assert (td0.alpha, td0.gamma, td0.lam) == (0.1, 1.0, 0.0)
    assert (q.alpha, q.gamma, q.epsilon, q.lam) == (0.1, 0.9, 0.1, 0.0)
    assert (w.learner.alpha, w.learner.gamma, w.learner.epsilon, w.learner.lam) == (
        0.15, 0.9, 0.1, 0.9)
    assert w.compare.q_learning.alpha == 0.1


@pytest.mark.parametrize("override, key", [
    ("learner.alpha=0", "learner.alpha"),
    ("learner.alpha=1.5", "learner.alpha"),
    ("learner.gamma=1.1", "learner.gamma"),
    ("learner.epsilon=-0.1", "learner.epsilon"),
    ("learner.lam=2", "learner.lam"),
    ("learner.algorithm=dyna", "learner.algorithm"),
    ("compare.q_learning.epsilon=1.5", "compare.q_learning.epsilon"),
    ("compare.q_learning.name=watkins", "compare.q_learning.name"),
    ("env.start=A", "env.start"),
    ("env.n_states=0", "env.n_states"),
    ("env.right_reward=abc", "env.right_reward"),
    ("rms_tolerance=0", "rms_tolerance"),
])
def test_bad_values_name_the_key(override, key):
    cfg = _compose("experiment=random_walk_watkins", override)
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        experiments.validate(cfg)


@pytest.mark.parametrize("preset, override, key", [
    ("random_walk_mc", "learner.alpha=1/m", "learner.alpha"),
    ("random_walk_mc", "learner.alpha=0", "learner.alpha"),
    ("random_walk_mc", "+learner.lam=0.5", "learner.lam"),
    ("random_walk_mc", "+learner.epsilon=0.1", "learner.epsilon"),
    ("random_walk_dyna_q", "learner.planning_steps=-1", "learner.planning_steps"),
    ("random_walk_dyna_q", "learner.planning_steps=1.5", "learner.planning_steps"),
    ("random_walk_dyna_q", "~learner.planning_steps", "learner.planning_steps"),
    ("random_walk_dyna_q", "+learner.lam=0.9", "learner.lam"),
    ("random_walk_q_kohen", "learner.rows=0", "learner.rows"),
    ("random_walk_q_kohen", "learner.width_start=0", "learner.width_start"),
    ("random_walk_q_kohen", "learner.width_end=5", "learner.width_end"),
    ("random_walk_q_kohen", "learner.som_alpha_start=1.5", "learner.som_alpha_start"),
    ("random_walk_q_kohen", "learner.som_alpha_end=0", "learner.som_alpha_end"),
    ("random_walk_q_kohen", "learner.som_steps=0", "learner.som_steps"),
    ("random_walk_q_kohen", "learner.epsilon=2", "learner.epsilon"),
    ("random_walk_q_kohen", "compare.watkins.lam=-1", "compare.watkins.lam"),
])
def test_chapter2_learners_bad_values_name_the_key(preset, override, key):
    cfg = _compose(f"experiment={preset}", override)
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        experiments.validate(cfg)


def test_chapter2_presets_carry_their_parameters():
    mc = _compose("experiment=random_walk_mc")
    dyna = _compose("experiment=random_walk_dyna_q")
    kohen = _compose("experiment=random_walk_q_kohen")
    assert (mc.learner.algorithm, mc.learner.alpha, mc.learner.gamma) == ("monte_carlo", "1/n", 1.0)
    assert set(mc.compare) == {"td0"}
    assert (dyna.learner.alpha, dyna.learner.epsilon, dyna.learner.planning_steps) == (0.1, 0.1, 5)
    assert (kohen.learner.rows, kohen.learner.cols) == (3, 7)
    for cfg in (dyna, kohen):
        assert set(cfg.compare) == {"q_learning", "watkins"}


@pytest.mark.parametrize("preset", ["random_walk_mc", "random_walk_dyna_q", "random_walk_q_kohen"])
def test_chapter2_tiny_runs(preset, tmp_path):
    summary = train.train(_compose(f"experiment={preset}", *TINY, "logger=none"), tmp_path)
    assert len(summary["value_mean"]) == 5
    main = summary["learners"][summary["learner"]]
    assert ("q_mean" in summary) == (preset != "random_walk_mc")
    assert ("shared_pairs" in main) == (preset == "random_walk_q_kohen")


def test_missing_epsilon_is_named():
    cfg = _compose("experiment=random_walk_q", "~learner.epsilon")
    with pytest.raises(ConfigError, match=r"learner\.epsilon is required"):
        experiments.validate(cfg)


def test_tiny_run_writes_summary_tensorboard_and_figures(tmp_path):
    cfg = _compose("experiment=random_walk_watkins", *TINY)
    train.train(cfg, tmp_path)
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert len(on_disk["q_mean"]) == 2 and len(on_disk["q_mean"][1]) == 5
    assert len(on_disk["value_mean"]) == 5
    assert set(on_disk["learners"]) == {"watkins", "q_learning"}
    assert len(on_disk["episodes_to_optimal"]["per_learner"]) == 3
    assert (tmp_path / "figures" / "rms_error.png").stat().st_size > 0
    assert (tmp_path / "figures" / "greedy_optimal_fraction.png").stat().st_size > 0
    events = EventAccumulator(str(tmp_path / "tb"), size_guidance={"scalars": 0, "images": 0})
    events.Reload()
    for name in ("watkins", "q_learning"):
        for tag in ("losses/rms_error", "charts/greedy_optimal_fraction", "charts/episode_length",
                    "charts/return"):
            steps = [e.step for e in events.Scalars(f"{tag}/{name}")]
            assert steps == list(range(1, 21))
    assert "figures/rms_error" in events.Tags()["images"]
    # the objective is the main learner's final RMS error, mean over learners: the last point of
    # its TensorBoard curve (logged from the per-episode record, not from the summary)
    final = events.Scalars("losses/rms_error/watkins")[-1].value
    assert on_disk["objective"] == pytest.approx(final, rel=1e-6)
    assert on_disk["objective"] == on_disk["learners"]["watkins"]["final_rms_error"]["mean"]
    assert on_disk["objective_direction"] == "minimize"


def test_td0_run_has_values_but_no_q_table(tmp_path):
    summary = train.train(_compose("experiment=random_walk_td0", *TINY,
                                   "logger=none"), tmp_path)
    assert "q_mean" not in summary and len(summary["value_mean"]) == 5
    assert "episodes_to_optimal" not in summary
    assert len(summary["episodes_to_rms_tolerance"]["per_learner"]) == 3
    assert not (tmp_path / "tb").exists()


@pytest.mark.slow
def test_cli_sweep(tmp_path):
    out = subprocess.run(
        [sys.executable, "train.py", "-m", "experiment=random_walk_q", *TINY, "logger=none",
         "learner.alpha=0.1,0.3", f"hydra.sweep.dir={tmp_path}"],
        capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    summaries = sorted(tmp_path.glob("*/summary.json"))
    assert len(summaries) == 2
    assert "Q(2,x)" in out.stdout


@pytest.mark.slow
def test_cli_reports_config_error(tmp_path):
    out = subprocess.run([sys.executable, "train.py", "experiment=random_walk_td0",
                          "learner.gamma=-1", f"hydra.run.dir={tmp_path}"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "learner.gamma" in out.stderr
