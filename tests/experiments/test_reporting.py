"""What a ct run tells its user per trial (issue 23): the learner-steps/s of each trial over
that trial's own wall time, compile time left out (reported once, by the compile plan), so a
run that compiled does not look as if it sped up over its trials."""

from __future__ import annotations

from types import SimpleNamespace

from torch_ctrl.experiments.ct import TrialReporter


def fake_trainer(steps: int, elapsed: float, compile_s: float | None) -> SimpleNamespace:
    return SimpleNamespace(learner_steps=steps, elapsed=elapsed,
                           compiled=SimpleNamespace(compile_s=compile_s))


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
