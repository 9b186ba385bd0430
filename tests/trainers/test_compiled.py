"""trainer.compile (issue 11): the compiled step equals the eager one to float64 rounding, keeps
the population contract and the divergence records, and ``auto`` says what it chose."""

import pytest
import torch

from tests.conftest import auto_compiles_with, make_cfg
from torch_ctrl.errors import ConfigError
from torch_ctrl.experiments import validate
from torch_ctrl.experiments.ct import build_run
from torch_ctrl.approximators.nrbf import NRBF
from torch_ctrl.ct.policy import ValueGradientPolicy
from torch_ctrl.ct.value import ValueLearner
from torch_ctrl.systems.transition import Transition
from torch_ctrl.trainers import compiled
from torch_ctrl.trainers.ct_trainer import CTTrainer

SHORT = ["trials=2", "env.trial_time=0.6", "env.start=random",
         "env.over_rotation=3.0", "env.penalty_time=0.1", "learner.test_trial=false"]


def run(mode, *extra):
    """A short run (float64 unless ``extra`` names a dtype)."""
    dtype = [] if any(e.startswith("dtype=") for e in extra) else ["dtype=float64"]
    trainer, _ = build_run(make_cfg(*SHORT, *dtype, f"trainer.compile={mode}", *extra))
    trainer.run()
    return trainer


def assert_close(a, b):
    """Same trials, steps and divergence records; weights and histories to float64 rounding."""
    assert a.global_step == b.global_step and a.learner_steps == b.learner_steps
    for p, q in zip(a._params, b._params):
        assert torch.allclose(p, q, rtol=1e-9, atol=1e-11)
    for name in b.history.data:
        assert torch.allclose(a.history[name], b.history[name], rtol=1e-9, atol=1e-11,
                              equal_nan=True), name
    keys = ("learner", "trial", "step", "global_step", "what")
    assert [{k: d[k] for k in keys} for d in a.diverged] == \
        [{k: d[k] for k in keys} for d in b.diverged]


def test_compiled_nrbf_equals_eager_divergence_included_and_keeps_the_population_contract():
    """Random starts, restarting learners of every count: no graph after the first step (the
    draws are made outside the graph, ``ODETrials._random_starts``)."""
    extra = ("population=3", "seed=4", "learner.eta_v=[50.0,1e30,50.0]", "env.over_rotation=1.0")
    trainer, _ = build_run(make_cfg(*SHORT, "dtype=float64", "trainer.compile=true", *extra))
    trainer.step()
    with torch.compiler.set_stance("fail_on_recompile"):   # nothing compiles after step 1
        trainer.run()
    comp, eager = trainer, run("false", *extra)
    assert comp.compiled.whole is not None
    restarts = comp.history["duration"][:, 0]
    assert restarts.unique().numel() == 3                   # each learner restarts on its own
    assert comp.compiled.active and comp.compiled.compile_s > 0
    assert comp.compiled.ready[0] == 3          # ready after the compiling first step (rates)
    assert not eager.compiled.active
    assert_close(comp, eager)
    assert [d["learner"] for d in comp.diverged] == [1]
    assert all(torch.isfinite(p).all() for p in comp._params)
    # the population contract: learner 2 of the batch is the single run of seed 4 + 2 (run
    # eager: it equals its compiled run to rounding, as above, without a second compile)
    single = run("false", "population=3", "seed=6", "learner.eta_v=50.0", "env.over_rotation=1.0")
    for p, q in zip(comp._params, single._params):
        assert torch.allclose(p[2], q[0], rtol=1e-9, atol=1e-11)
    assert not torch.allclose(comp._params[0][0], comp._params[0][2])   # learners differ


def test_the_compiled_pendulum_step_is_one_graph_and_equals_eager(monkeypatch):
    """Fixed starts (the thesis's): learning, acting, plant step, trial ends and restarts in one
    graph (compiled here with ``fullgraph=True``, which raises at a graph break; no recompile
    over trial ends and the terminal second). Centres moved at trial ends (as SOM placement
    does) make the compiled step recompute the features of ``x(t - dt)`` it would otherwise
    reuse."""
    real = torch.compile

    def moved_centres(mode):
        trainer, _ = build_run(make_cfg(*SHORT, "dtype=float64", f"trainer.compile={mode}",
                                        "population=3", "seed=1", "env.start=fixed", "trials=3",
                                        "env.over_rotation=3.5", "env.trial_time=1.0"))
        trainer.register("post_learner_trial",
                         lambda t, ended: t.learner.value.centres_1.mul_(1.1))
        trainer.step()
        with torch.compiler.set_stance("fail_on_recompile"):
            trainer.run()
        return trainer

    monkeypatch.setattr(compiled.torch, "compile",
                        lambda fn, **kw: real(fn, **{**kw, "fullgraph": True}))
    comp = moved_centres("true")
    monkeypatch.undo()
    assert comp.compiled.whole is not None
    assert comp.history["duration"].min() < 1.0      # over-rotations end trials early, at
    assert comp.history["duration"][:, 1].unique().numel() > 1   # other steps in each learner
    assert_close(comp, moved_centres("false"))


@pytest.mark.slow
def test_compiled_mlp_with_learned_affine_model_equals_eager():
    extra = ("population=2", "approximator=mlp", "approximator.hidden=[8]", "learner.eta_v=1.0",
             "model=affine")
    comp, eager = run("true", *extra), run("false", *extra)
    assert comp.compiled.active
    assert_close(comp, eager)
    assert eager.history["model_rms"][:, 0].isfinite().all()


def test_auto_is_one_rule_by_the_steps_ahead_whatever_the_dtype(capsys):
    """``auto`` compiles a run with at least ``AUTO_MIN_STEPS`` steps ahead, float64 included,
    and says why it stays eager for a shorter one."""
    trainer = run("auto", "population=2", "dtype=float32")   # a few hundred steps: no pay-off
    assert not trainer.compiled.active
    assert trainer.compiled.reason == ("trainer.compile=auto: eager (the run's 70 steps are "
                                       "fewer than 10,000: compiling would not pay)")
    assert trainer.compiled.reason in capsys.readouterr().out
    for dtype in ("float32", "float64"):                  # 21,000 steps ahead: compiled
        long, _ = build_run(make_cfg(f"dtype={dtype}", "trainer.compile=auto"))
        assert compiled.steps_ahead(long) == 21_000
        assert long.compiled.active and long.compiled.reason == "trainer.compile=auto: compiling"


@pytest.mark.slow
def test_auto_compiles_the_default_docking_run():
    """float64 at the thesis's rates, 500,000 steps ahead (built, not run: its PD fit takes a
    few seconds)."""
    from torch_ctrl.experiments import docking
    dock = docking.build_run(make_cfg("experiment=docking_ctrl", "trainer.compile=auto"))[0]
    assert compiled.steps_ahead(dock) == 500_000 and dock.compiled.active


def test_auto_falls_back_where_compile_is_unavailable_or_fails(monkeypatch, capsys):
    eager = run("false", "population=2", "dtype=float32")
    monkeypatch.setattr(compiled, "unavailable", lambda trainer: "no C++ compiler (test)")
    trainer = run("auto", "population=2", "dtype=float32")
    assert trainer.compiled.reason == "trainer.compile=auto: eager (no C++ compiler (test))"
    with pytest.raises(RuntimeError, match=r"cannot compile \(no C\+\+ compiler"):
        run("true", "population=2")
    monkeypatch.undo()

    def broken(fn, **kwargs):
        def fail(*args):
            raise RuntimeError("backend exploded")
        return fail
    auto_compiles_with(monkeypatch, broken)
    trainer = run("auto", "population=2", "dtype=float32")
    assert not trainer.compiled.active
    assert trainer.compiled.reason == "trainer.compile=auto: eager (compiling failed: " \
                                      "backend exploded)"
    assert "compiling failed" in capsys.readouterr().out
    for p, q in zip(trainer._params, eager._params):        # nothing was lost in the attempt
        assert torch.equal(p, q)


def test_auto_raises_where_compiling_fails_after_part_of_the_step_ran(monkeypatch):
    """Random starts break the graph: a failure compiling the graph after the break comes
    after learning and acting ran; running the step again eager would learn twice."""
    calls = []
    real = torch.compile

    def second_fails(gm, inputs):
        calls.append(gm)
        if len(calls) > 1:
            raise RuntimeError("second graph exploded")
        return gm.forward
    auto_compiles_with(monkeypatch,
                       lambda fn, **kw: real(fn, backend=second_fails, dynamic=False))
    with pytest.raises(RuntimeError, match="after part of the step had run"):
        run("auto", "population=2", "dtype=float32")


def test_trainer_compile_is_validated():
    for ok in ("auto", "true", "false"):
        validate(make_cfg(f"trainer.compile={ok}"))
    with pytest.raises(ConfigError, match="trainer.compile"):
        validate(make_cfg("trainer.compile=sometimes"))


class ClockEnv:
    """Two learners whose plant step reads a Python step counter (as the docking simulator's
    tick), so a compiled plant step would need a new graph at every step."""

    metrics = ("duration",)

    def __init__(self) -> None:
        self.P, self.dt, self.k = 2, 0.02, 0
        self.x = torch.tensor([[0.3, -0.2], [0.1, 0.4]], dtype=torch.float64)

    def step(self, u, active=None) -> Transition:
        self.k += 1
        self.x = self.x + 0.01 * u - 0.001 * self.k * self.x
        none = torch.zeros(2, dtype=torch.bool)
        return Transition(-self.x.pow(2).sum(1), none, none, none, {})


class GainOne:
    learns, action_dim = False, 1

    def gain_vjp(self, x, a):
        return a[:, 1:2]


def clock_trainer(mode):
    value = NRBF(2, [-1, -1], [1, 1], [5, 5], 1, [False, False], 1.0).double()
    learner = ValueLearner(value, dt=0.02, tau_v=1.0, kappa=0.1, eta_v=2.0)
    return CTTrainer(ClockEnv(), learner, ValueGradientPolicy(GainOne(), 1.0, 0.1), None,
                     trials=None, max_steps=60, compile=mode)


@pytest.mark.slow
def test_a_step_that_recompiles_every_step_ends_eager_with_the_eager_results():
    """Dynamo's recompile limit makes the step eager (its own rule); the results stay right,
    and the step's code copy (``compiled._own``) keeps the limit to this trainer."""
    comp, eager = clock_trainer("true"), clock_trainer("false")
    comp.run()
    eager.run()
    assert comp.compiled.active
    torch.testing.assert_close(comp.learner.value.weight, eager.learner.value.weight,
                               rtol=1e-9, atol=1e-12)
    assert comp.learner.value.weight.abs().max() > 0


class Hold:
    """A fixed controller (no value learner)."""

    action_dim = 1

    def act(self, x, grad_x=None, noise=None):
        return -x[:, :1]


def test_a_trainer_without_a_value_learner_runs_eager_and_says_so(capsys):
    trainer = CTTrainer(ClockEnv(), None, Hold(), None, trials=None, max_steps=5, compile="true")
    trainer.run()
    assert not trainer.compiled.active and trainer.global_step == 5
    assert "trainer.compile=true: eager (no value learner to compile)" in capsys.readouterr().out
