"""The precompiled whole step (``torch_ctrl.trainers.precompiled``): saved by one process,
loaded by a fresh one without tracing, equal to the traced step and to eager to rounding; a
corrupt, stale or foreign file is found out and replaced, never run."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from tests.conftest import make_cfg
from torch_ctrl.experiments.ct import build_run
from torch_ctrl.trainers import compiled, precompiled

# every test traces a compiled step (30-150 s each on 2 cores): run with -m slow
pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[2]
# fixed starts (one graph), float64, learners over-rotating at different steps
RUN = ["population=3", "seed=1", "dtype=float64", "trials=3", "env.start=fixed",
       "env.trial_time=1.0", "env.over_rotation=3.5", "env.penalty_time=0.1",
       "learner.test_trial=false"]
CHILD = """
import sys, torch
from tests.conftest import make_cfg
from torch_ctrl.experiments.ct import build_run
trainer, _ = build_run(make_cfg(*sys.argv[2:]))
trainer.run()
torch.save({"params": [p.detach() for p in trainer._params],
            "history": trainer.history.data, "steps": trainer.global_step}, sys.argv[1])
"""


def child_run(cache: Path, out: Path, *overrides: str) -> str:
    """A compiled run in a fresh process whose inductor cache is ``cache``; its log."""
    env = {**os.environ, "TORCHINDUCTOR_CACHE_DIR": str(cache), "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", CHILD, str(out), *RUN, "trainer.compile=true",
                           *overrides], cwd=ROOT, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout


def result_of(trainer) -> dict:
    return {"params": [p.detach() for p in trainer._params], "history": trainer.history.data,
            "steps": trainer.global_step}


def eager_result(*overrides: str) -> dict:
    trainer, _ = build_run(make_cfg(*RUN, *overrides))
    trainer.run()
    return result_of(trainer)


def assert_close(a: dict, b: dict, rtol: float = 1e-9) -> None:
    """Same steps; weights and histories to float64 rounding."""
    assert a["steps"] == b["steps"]
    for p, q in zip(a["params"], b["params"]):
        assert torch.allclose(p, q, rtol=rtol, atol=1e-11)
    for name, h in b["history"].items():
        assert torch.allclose(a["history"][name], h, rtol=rtol, atol=1e-11,
                              equal_nan=True), name


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """A cache directory where a fresh process traced and saved the step, and that run."""
    cache = tmp_path_factory.mktemp("inductor")
    log = child_run(cache, cache / "first.pt")
    return cache, log, torch.load(cache / "first.pt")


def whole_step_in(path: Path, signature: str) -> bool:
    """Whether ``path`` holds a whole precompiled step of ``signature`` (header and checksum)."""
    try:
        header, _ = precompiled._read(path, signature)
    except (OSError, precompiled.Unusable):
        return False
    return "not_one_graph" not in header


def the_file(cache: Path) -> Path:
    files = list((cache / precompiled.DIRECTORY).iterdir())
    assert len(files) == 1
    return files[0]


def test_a_fresh_process_loads_the_saved_step_and_gets_the_traced_and_eager_results(
        saved, tmp_path):
    cache, first_log, first = saved
    assert "compiled and saved (none saved yet)" in first_log
    log = child_run(cache, tmp_path / "loaded.pt")
    assert "compiled, saved step reused" in log and "traced" not in log
    loaded, eager = torch.load(tmp_path / "loaded.pt"), eager_result()
    duration = eager["history"]["duration"]
    assert duration.min() < 1.0 and duration[:, 1].unique().numel() > 1   # trials end apart
    for p, q in zip(loaded["params"], first["params"]):
        assert torch.equal(p, q)                   # the traced step's kernel
    assert_close(loaded, eager)                    # eager to float64 rounding
    times = json.loads((cache / "torch_ctrl_compile_times.json").read_text())
    assert len(times) == 1 and list(times.values())[0] > 0     # the trace, not the load


@pytest.mark.parametrize("damage", ["garbage", "truncated", "source", "signature"])
def test_a_damaged_stale_or_foreign_file_is_refused_before_it_is_unpickled(
        saved, tmp_path, monkeypatch, damage):
    path = tmp_path / "step"
    data = the_file(saved[0]).read_bytes()
    head, _, payload = data.partition(b"\n")
    header = json.loads(head)
    key = header["signature"]
    if damage == "garbage":
        data = b"\x00not a step\n" + payload
    elif damage == "truncated":
        data = head + b"\n" + payload[: len(payload) // 2]
    elif damage == "source":
        assert "torch_ctrl.trainers.ct_trainer" in header["sources"]
        header["sources"]["torch_ctrl.trainers.ct_trainer"] = "0" * 64
        data = json.dumps(header).encode() + b"\n" + payload
    else:
        key += "/another"
    path.write_bytes(data)
    why = {"garbage": "its header is not JSON", "truncated": "its payload is corrupt",
           "source": "the source of torch_ctrl.trainers.ct_trainer changed",
           "signature": "saved for another signature"}[damage]
    unpickled = []
    monkeypatch.setattr(torch.compiler, "load_compiled_function",
                        lambda *a, **k: unpickled.append(a))
    with pytest.raises(precompiled.Unusable, match=why):
        precompiled.load(path, key, ())
    assert unpickled == []                         # refused from its header, never unpickled


def test_a_corrupt_file_is_replaced_by_a_new_trace(saved, tmp_path, monkeypatch, capsys):
    cache, _, first = saved
    copy = tmp_path / "cache"
    shutil.copytree(cache, copy)
    monkeypatch.setenv("TORCHINDUCTOR_CACHE_DIR", str(copy))    # inductor's kernels warm
    path = the_file(copy)
    path.write_bytes(path.read_bytes()[:-100])
    trainer, _ = build_run(make_cfg(*RUN, "trainer.compile=true"))
    trainer.run()
    assert "compiled, traced again: its payload is corrupt" in \
        capsys.readouterr().out
    assert_close(result_of(trainer), first)
    assert whole_step_in(path, compiled._signature(trainer))    # a whole file again


def first_call_args(*overrides: str) -> tuple:
    """A compiled trainer and the arguments of its first whole step."""
    trainer, _ = build_run(make_cfg(*RUN, "trainer.compile=true", *overrides))
    active = trainer.active
    trainer.noise.refill()
    trainer._check_reuse()
    return trainer, trainer.env.x, active


def test_guards_that_fail_for_a_trainer_of_the_same_signature_make_the_file_unusable(saved):
    """The trial length is no part of the signature but a constant of the graph: the saved
    step's guards fail (the plan then traces and saves, as for a corrupt file)."""
    path = the_file(saved[0])
    args = first_call_args()
    key = compiled._signature(args[0])
    assert precompiled.check(precompiled.load(path, key, args), args) is None
    args = first_call_args("env.trial_time=0.9")
    assert compiled._signature(args[0]) == key
    with pytest.raises(precompiled.Unusable, match="its guards fail for this trainer"):
        precompiled.load(path, key, args)


def test_a_step_that_is_not_one_graph_is_traced_and_marked(tmp_path, monkeypatch, capsys):
    """Random starts break the graph: the trace says so, a header records it, and the next
    trainer goes straight to ``torch.compile`` (no second try)."""
    path = tmp_path / "step"
    monkeypatch.setattr(precompiled, "path_for", lambda root, signature: path)
    traces, save = [], precompiled.save
    monkeypatch.setattr(precompiled, "save", lambda *a: traces.append(a) or save(*a))
    logs = []
    for _ in range(2):
        trainer, _ = build_run(make_cfg(*RUN, "env.start=random", "trials=1",
                                        "trainer.compile=true"))
        trainer.run()
        logs.append(capsys.readouterr().out)
    assert "compiled, traced (no saved step: not one graph" in logs[0]
    assert "compiled, traced (no saved step: not one graph" in logs[1]
    assert len(traces) == 1
    key = compiled._signature(trainer)
    header = json.loads(path.read_bytes().partition(b"\n")[0])
    assert "not_one_graph" in header and not whole_step_in(path, key)
    with pytest.raises(precompiled.NotOneGraph):
        precompiled.load(path, key, ())
    header["package"] = "0" * 64                     # found with other sources: try again
    path.write_bytes(json.dumps(header).encode() + b"\n")
    with pytest.raises(precompiled.Unusable, match="other sources"):
        precompiled.load(path, key, ())


def test_centres_moved_at_trial_ends_under_a_saved_and_a_loaded_step(tmp_path, monkeypatch,
                                                                     capsys):
    """As SOM placement does: the step recomputes the features of ``x(t - dt)`` it would
    otherwise reuse; the saved step (in the process that traced it) and the loaded one (a
    second trainer) equal eager."""
    path = tmp_path / "step"
    monkeypatch.setattr(precompiled, "path_for", lambda root, signature: path)

    def moved_centres(mode):
        trainer, _ = build_run(make_cfg(*RUN, f"trainer.compile={mode}"))
        trainer.learner_callbacks.append(lambda t, ended: t.learner.value.centres_1.mul_(1.1))
        trainer.run()
        return result_of(trainer), capsys.readouterr().out

    (saved, log_saved), (loaded, log_loaded) = moved_centres("true"), moved_centres("true")
    assert "compiled and saved (none saved yet)" in log_saved
    assert "compiled, saved step reused" in log_loaded
    eager, _ = moved_centres("false")
    assert_close(saved, eager)
    assert_close(loaded, eager)


def test_a_step_saved_for_another_vector_isa_is_refused_and_traced_again(saved, tmp_path):
    """Kernels built for another ISA would compute garbage: the file (named for the ISA too)
    is refused, and the step traced again equals eager."""
    cache = tmp_path / "cache"
    shutil.copytree(saved[0], cache)
    header = json.loads(the_file(cache).read_bytes().partition(b"\n")[0])
    path, (head, _, payload) = the_file(cache), the_file(cache).read_bytes().partition(b"\n")
    header["isa"] = "another_isa -mfoo"
    path.write_bytes(json.dumps(header).encode() + b"\n" + payload)
    log = child_run(cache, tmp_path / "out.pt")
    assert "saved for the vector ISA 'another_isa'" in log and "compiled, traced again" in log
    assert_close(torch.load(tmp_path / "out.pt"), eager_result())


def test_a_guarded_constant_keeps_its_own_slot_and_a_function_attribute_is_not_saved(
        saved, tmp_path, capsys):
    """Two configs of one signature that differ in a guarded constant (the trial length) are
    kept side by side, each loaded where its guards pass; ``policy.squash`` (once a function
    attribute, whose identity guard torch does not save) is guarded by its name."""
    cache = tmp_path / "cache"
    shutil.copytree(saved[0], cache)
    log = child_run(cache, tmp_path / "other.pt", "env.trial_time=0.9")
    assert "its guards fail for this trainer: saved for another " in log
    assert "compiled, traced again" in log and "L['" not in log and "==" not in log
    assert len(list((cache / precompiled.DIRECTORY).iterdir())) == 2      # the first kept
    assert "compiled, saved step reused" in child_run(cache, tmp_path / "a.pt")
    assert "compiled, saved step reused" in child_run(cache, tmp_path / "b.pt",
                                                      "env.trial_time=0.9")
    assert_close(torch.load(tmp_path / "b.pt"), eager_result("env.trial_time=0.9"))
    log = child_run(cache, tmp_path / "clip.pt", "policy.squash=clip")
    assert "compiled, saved step reused" not in log
    assert_close(torch.load(tmp_path / "clip.pt"), eager_result("policy.squash=clip"))
    seen: list[str] = []
    keep = precompiled._saved_guards(seen)
    entry = type("Guard", (), {"is_global": False, "guard_type": "ID_MATCH",
                               "name": "trainer.policy.act"})
    assert keep([entry]) == [False] and seen == ["ID_MATCH trainer.policy.act"]


def test_a_learned_model_step_is_saved_and_loaded(tmp_path):
    """The affine model's networks hold their model (not a bound method, whose identity guard
    torch would not save): its step saves, and a fresh process loads it, equal to eager."""
    cache = tmp_path / "cache"
    assert "compiled and saved (none saved yet)" in child_run(
        cache, tmp_path / "a.pt", "model=affine")
    assert "compiled, saved step reused" in child_run(cache, tmp_path / "b.pt", "model=affine")
    assert_close(torch.load(tmp_path / "b.pt"), eager_result("model=affine"))
