"""What a ct run tells its user per trial (issue 23): the learner-steps/s of each trial over
that trial's own wall time, compile time left out (reported once, by the compile plan), so a
run that compiled does not look as if it sped up over its trials."""

from __future__ import annotations

from types import SimpleNamespace

from torch_ctrl.experiments.ct import TrialReporter, result_line


def fake_trainer(steps: int, elapsed: float, compile_s: float | None,
                 ready: tuple[int, float] | None = None) -> SimpleNamespace:
    """What the reporter reads of a trainer: its counters and its compile plan's."""
    return SimpleNamespace(learner_steps=steps, elapsed=elapsed,
                           compiled=SimpleNamespace(compile_s=compile_s, ready=ready))


def test_each_trial_rate_is_its_own_steps_over_its_own_time_without_the_compile():
    reporter = TrialReporter(cfg=None, logger=None, run_dir=None, goal="t_up")
    reporter.start(fake_trainer(0, 0.0, None))
    # trial 1: 1,000 steps in 12 s, of which 10 s compiling; trial 2: 1,000 steps in 1 s
    assert reporter._trial_rate(fake_trainer(1000, 12.0, 10.0)) == 500.0
    assert reporter._trial_rate(fake_trainer(2000, 13.0, 10.0)) == 1000.0


def test_a_resumed_run_counts_from_its_resume():
    reporter = TrialReporter(cfg=None, logger=None, run_dir=None, goal="t_up")
    reporter.start(fake_trainer(5000, 40.0, None))         # the checkpoint's counters
    assert reporter._trial_rate(fake_trainer(5400, 42.0, None)) == 200.0


def test_after_a_compile_the_first_trial_counts_from_when_the_step_was_ready():
    reporter = TrialReporter(cfg=None, logger=None, run_dir=None, goal="t_up")
    reporter.start(fake_trainer(0, 0.0, None))
    # 300 eager probe steps in 3 s, 10 s compiling (or loading), then 1,000 steps in 1 s: the
    # plan noted (300 steps, 3 s less compile) when its step was ready
    assert reporter._trial_rate(fake_trainer(1300, 14.0, 10.0, ready=(300, 3.0))) == 1000.0
    assert reporter._trial_rate(fake_trainer(2300, 15.0, 10.0, ready=(300, 3.0))) == 1000.0


def summary(status: str = "ok") -> dict:
    return {"first_success_trial_median": None, "success_rate": 0.0, "status": status,
            "learner_steps_per_s": 526.0, "wall_s": 40.0, "trials_run": 3, "trials": 20}


def test_the_result_line_says_its_rate_is_overall_with_the_compile_and_an_interruption():
    assert "526 learner-steps/s overall | 40.0 s" in result_line(summary(), 0.0)
    assert "526 learner-steps/s overall, incl. 25.3 s compile |" in result_line(summary(), 25.3)
    assert result_line(summary("interrupted"), 0.0).endswith(
        "40.0 s (interrupted after 3/20 trials)")
