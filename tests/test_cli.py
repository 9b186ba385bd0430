"""The command line tells the truth (issue 14): every key is read or refused (exit 2 naming it),
a mismatching checkpoint says how to resume it, ``--help`` names every group, sweep jobs are
labelled. ``main`` runs in-process (Hydra parses ``sys.argv``); one test runs a subprocess."""

from __future__ import annotations

import os
import re
import runpy
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from omegaconf import OmegaConf

import train
from tests.conftest import CONF, TRAINING_PRESETS, make_cfg
from torch_ctrl import experiments
from torch_ctrl.config import is_read, leaves, track_reads
from torch_ctrl.errors import ConfigError

ROOT = Path(CONF).parent
PRESETS = TRAINING_PRESETS
GROUPS = sorted(p.name for p in Path(CONF).iterdir() if p.is_dir() and p.name != "hydra")
TINY_PENDULUM = ["population=2", "trials=2", "env.trial_time=1.0", "logger=none"]
TINY_WALK = ["experiment=random_walk_td0", "population=3", "trials=10", "logger=none"]
# a group each task does not use
UNUSED = {"ct": "+som=batch", "random_walk": "approximator=nrbf",
          "som_figures": "monitor=som", "docking": "monitor=som"}


def cli(monkeypatch, capsys, run_dir: Path, *args: str) -> tuple[int, str, str]:
    """``python train.py *args`` in-process: (exit code, stdout, stderr)."""
    monkeypatch.setattr(sys, "argv", ["train.py", *args, f"hydra.run.dir={run_dir}",
                                      "hydra/job_logging=disabled",
                                      "hydra/hydra_logging=disabled"])
    code = 0
    try:
        train.main()
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("preset", PRESETS)
def test_every_preset_refuses_appended_keys_and_unused_groups(preset):
    task = make_cfg(f"experiment={preset}").task
    for extra, named in (("+learner.eta=5", "learner.eta=5"), ("+env.foo=1", "env.foo=1"),
                         (UNUSED[task], UNUSED[task].lstrip("+").split("=")[0] + ":")):
        group = re.escape(named.split(".")[0])           # or the whole group, if unused
        with pytest.raises(ConfigError, match=f"({re.escape(named)}|{group}:).*task {task} does"):
            experiments.validate(make_cfg(f"experiment={preset}", extra))


@pytest.mark.parametrize("preset", PRESETS)
def test_a_preset_config_holds_only_what_its_task_reads(preset):
    cfg = make_cfg(f"experiment={preset}")
    module = experiments.get(cfg.task)
    with track_reads() as reads:
        experiments.validate(cfg)
    nodes = {key.split(".")[0] for key in leaves(cfg)}
    uses = module.uses(cfg) if hasattr(module, "uses") else module.USES
    assert nodes <= set(experiments.COMMON) | set(uses)
    assert [key for key in leaves(cfg) if not is_read(key, reads)] == []


@pytest.mark.parametrize("overrides", [[f"experiment={p}"] for p in PRESETS]
                         + [["model=nrbf"], ["model=affine"], ["env=cartpole", "model=affine"]])
def test_every_config_resolves_for_cfg_job_resolve(overrides):
    """``--cfg job --resolve`` resolves in place (a list default of ``oc.select`` once could not)."""
    cfg = make_cfg(*overrides)
    OmegaConf.resolve(cfg)        # raised UnsupportedValueType for a plain-list default
    for node in ("approximator", "model.network"):
        counts = OmegaConf.select(cfg, f"{node}.counts")
        assert counts is None or all(isinstance(n, int) for n in counts), (node, counts)


def test_a_learned_nrbf_model_gives_the_pendulum_its_trials():
    """``python train.py model=nrbf`` runs the 50 trials its model needs (docs/pendulum.md);
    an explicit ``trials=`` wins."""
    assert make_cfg("model=nrbf").trials == 50
    assert make_cfg("model=nrbf", "trials=7").trials == 7
    assert make_cfg().trials == 20


def test_unused_group_exits_2_naming_it(monkeypatch, capsys, tmp_path):
    code, _, err = cli(monkeypatch, capsys, tmp_path, *TINY_WALK, "approximator=mlp")
    assert code == 2
    assert "approximator: task random_walk does not use this group" in err
    assert not (tmp_path / "summary.json").exists()


def test_docking_with_an_approximator_exits_2(monkeypatch, capsys, tmp_path):
    code, _, err = cli(monkeypatch, capsys, tmp_path, "experiment=docking_pd", "approximator=mlp",
                       "env.duration=400", "logger=none")
    assert code == 2 and "approximator" in err


def test_appended_key_nothing_reads_exits_2(monkeypatch, capsys, tmp_path):
    code, _, err = cli(monkeypatch, capsys, tmp_path, *TINY_PENDULUM, "+learner.eta=5")
    assert code == 2 and "learner.eta=5: task ct does not read this key" in err
    assert "eta_v" in err                        # the keys it does read, for the typo


def test_resume_for_a_task_that_cannot_resume_exits_2(monkeypatch, capsys, tmp_path):
    ck = tmp_path / "checkpoint.pt"
    ck.write_bytes(b"not used")
    code, _, err = cli(monkeypatch, capsys, tmp_path / "run", *TINY_WALK, f"resume={ck}")
    assert code == 2 and "task random_walk cannot resume" in err


@pytest.mark.parametrize("override, key", [
    ("learner.eta_v=true", "learner.eta_v"), ("seed=true", "seed"),
    ("policy.exploration.sigma_0=inf", "policy.exploration.sigma_0"),
    ("approximator.init_scale=inf", "approximator.init_scale"),
    ("learner.eta_v=[50,nan]", "learner.eta_v"), ("env.friction=nan", "env.friction"),
])
def test_booleans_nan_and_infinities_exit_2_naming_the_key(monkeypatch, capsys, tmp_path,
                                                            override, key):
    code, _, err = cli(monkeypatch, capsys, tmp_path, *TINY_PENDULUM, override)
    assert code == 2 and f"{key}=" in err and "is invalid" in err


@pytest.mark.parametrize("override, key", [
    ("seed=99999999999999999999999", "seed"), ("seed=9223372036854775807", "seed"),
    ("env.u_max=18446744073709551616", "env.u_max"), ("learner.eta_v=1.7e308", "learner.eta_v"),
    ("env.dt=5e-324", "env.dt"), ("policy.c=-1.7e308", "policy.c"),
])
def test_numeric_extremes_exit_2_in_one_line_naming_the_key(monkeypatch, capsys, tmp_path,
                                                           override, key):
    code, _, err = cli(monkeypatch, capsys, tmp_path, *TINY_PENDULUM, override)
    assert code == 2 and err.startswith(f"config error: {key}=") and "is invalid" in err
    assert err.count("\n") == 1


@pytest.mark.parametrize("model, override", [("nrbf", "model.nlms_step=true"),
                                             ("nrbf", "model.eta_m=inf"),
                                             ("affine", "model.network.init_scale=inf")])
def test_learned_model_numbers_are_checked_at_compose_time(model, override):
    with pytest.raises(ConfigError, match=override.split("=")[0].replace(".", r"\.")):
        experiments.validate(make_cfg(f"model={model}", override))


def test_mismatching_checkpoint_names_both_values_and_the_command(monkeypatch, capsys,
                                                                  tmp_path):
    first = tmp_path / "first"
    code, out, _ = cli(monkeypatch, capsys, first, *TINY_PENDULUM, "learner.tau_v=2.0")
    assert code == 0 and "summary:" in out
    ck = first / "checkpoint.pt"
    code, _, err = cli(monkeypatch, capsys, tmp_path / "second", *TINY_PENDULUM, "trials=4",
                       f"resume={ck}")
    assert code == 2
    assert "learner.tau_v: checkpoint 2.0, this run 1.0" in err
    command = err.split("resume it with:\n")[1].strip()
    # the writer's overrides, with this command's own trials=4 in place of the writer's trials=2
    saved = yaml.safe_load((first / ".hydra" / "overrides.yaml").read_text())
    words = command.split()
    assert words[:2] == ["python", "train.py"] and words[-1] == f"resume={ck}"
    assert sorted(words[2:-1]) == sorted([o for o in saved if o != "trials=2"] + ["trials=4"])
    code, out, _ = cli(monkeypatch, capsys, tmp_path / "third", *command.split()[2:])
    assert code == 0 and f"resumed from {ck} at trial 2" in out
    assert "population 2, 4 trials" in out


def test_hydras_own_errors_exit_2_in_one_line_with_the_nearest_key(tmp_path):
    """A key the config lacks: Hydra's refusal in one line, answered with the nearest key on
    the first try (Hydra's own hint was to append it with ``+``, which the task then refuses;
    bad override syntax takes the same path)."""
    out = subprocess.run([sys.executable, "train.py", "populaton=8", f"hydra.run.dir={tmp_path}"],
                         capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 2 and out.stdout == ""
    assert out.stderr.startswith("config error: populaton=8: no such key; did you mean "
                                 "population? (top-level keys: ")
    assert out.stderr.count("\n") == 1 and "HYDRA_FULL_ERROR" not in out.stderr


def hydra_cli(monkeypatch, capsys, run_dir: Path, *args: str) -> tuple[int, str]:
    """``python train.py *args`` in-process through ``train.py``'s ``__main__`` handling of
    Hydra's own errors: (exit code, stderr)."""
    monkeypatch.setattr(sys, "argv", ["train.py", *args, f"hydra.run.dir={run_dir}",
                                      "hydra/job_logging=disabled",
                                      "hydra/hydra_logging=disabled"])
    with pytest.raises(SystemExit) as exc, train.hydra_errors_exit_2():
        train.main()
    return exc.value.code, capsys.readouterr().err


@pytest.mark.parametrize("args, said", [
    (["learner.eta_vv=5"], "learner.eta_vv=5: no such key; did you mean learner.eta_v? "
                           "(learner keys: early_stop, eta_v, "),
    (["experiment=cartpole_swingup", "env.polemass=2"],
     "env.polemass=2: no such key; did you mean env.pole_mass? (env keys: "),
    (["learnr.eta_v=5"], "learnr.eta_v=5: no such key; did you mean learner.eta_v? (top-level"),
    (["-m", "learner.eta_v=25,50", "learner.zzz=5"],
     "learner.zzz=5: no such key (learner keys: early_stop, eta_v, integrator, kappa, "),
])
def test_a_misspelt_key_is_answered_with_the_nearest_keys(monkeypatch, capsys, tmp_path, args,
                                                          said):
    code, err = hydra_cli(monkeypatch, capsys, tmp_path, *args)
    assert code == 2 and err.startswith(f"config error: {said}") and err.count("\n") == 1, err
    if "did you mean" in said:                   # only the nearest, not every key alike
        assert " or " not in err.split("?")[0]
    else:                                        # nothing near: how a new key is added
        assert err.endswith("a key the config lacks is added with +learner.zzz=5)\n")


def test_a_missing_mandatory_key_is_one_line_naming_it(monkeypatch, capsys, tmp_path):
    code, _, err = cli(monkeypatch, capsys, tmp_path, "experiment=evaluate")
    assert code == 2 and err.count("\n") == 1, err
    assert err.startswith("config error: evaluate.checkpoint is required (the path of a "
                          "checkpoint.pt): set it on the command line, evaluate.checkpoint=...")


@pytest.mark.slow     # a subprocess each; the fast tests check the texts in-process
@pytest.mark.parametrize("args, said", [
    (["experiment=evaluate"], "evaluate.checkpoint is required"),
    (["learner.eta_vv=5"], "did you mean learner.eta_v?"),
    (["env=custom", "env._target_=no_such_module_34.Plant"], "no module named no_such_module_34"),
    (["env=custom", "env._target_=torch_ctrl.systems.pendulum.Nope"],
     "has no class Nope (its classes: "),
    (["env=custom", "env._target_=broken_34.Plant"], "it imports not_installed_dependency_34"),
    (["experiment=gym_pendulum", "env.design=broken_34.Design"],
     "env.design=broken_34.Design: the module broken_34"),
])
def test_each_message_is_one_line_and_exit_2_in_a_process(tmp_path, args, said):
    (tmp_path / "broken_34.py").write_text("import not_installed_dependency_34\n")
    out = subprocess.run([sys.executable, str(ROOT / "train.py"), *args,
                          f"hydra.run.dir={tmp_path / 'run'}"], cwd=tmp_path,
                         env={**os.environ, "PYTHONPATH": str(tmp_path)},
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and out.stdout == "" and out.stderr.count("\n") == 1, out
    assert out.stderr.startswith("config error: ") and said in out.stderr


def test_a_slurm_sweep_without_a_scheduler_exits_2_in_one_line(monkeypatch, capsys):
    monkeypatch.setattr(train.shutil, "which", lambda name: None)
    with pytest.raises(SystemExit) as exc:
        train.require_scheduler(["-m", "hydra/launcher=slurm", "seed=0,256"])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "no SLURM scheduler on this machine" in err
    assert err.count("\n") == 1
    train.require_scheduler(["-m", "hydra/launcher=joblib", "seed=0,256"])   # others go on


def test_help_names_every_group_option_and_the_docs(monkeypatch, capsys):
    """``python train.py --help``: train.py's ``__main__`` block run in-process (``runpy``: the
    text is the subject here; test_hydras_own_errors_exit_2_in_one_line_with_its_hint runs the
    script as a process)."""
    monkeypatch.setattr(sys, "argv", ["train.py", "--help"])
    monkeypatch.chdir(ROOT)
    with pytest.raises(SystemExit) as exc:
        runpy.run_path(str(ROOT / "train.py"), run_name="__main__")
    out = capsys.readouterr()
    assert exc.value.code == 0, out.err
    for group in GROUPS:
        options = sorted(p.stem for p in (Path(CONF) / group).glob("*.yaml"))
        assert f"{group}: {', '.join(options)}" in out.out, group
        assert any(line.split()[:1] == [group] for line in out.out.splitlines()), group
    for preset in PRESETS:
        assert any(line.split()[:1] == [preset] for line in out.out.splitlines()), preset
    for text in ("docs/config.md", "docs/cli.md", "--cfg job --resolve", "population=",
                 "hydra/sweeper="):
        assert text in out.out, text


def test_sweeper_presets_set_each_tasks_direction():
    for task, direction in (("pendulum", "maximize"), ("random_walk", "minimize"),
                            ("som_figures", "minimize"), ("docking", "minimize")):
        node = OmegaConf.load(Path(CONF) / "hydra" / "sweeper" / f"{task}.yaml")
        assert node.direction == direction and node.defaults == ["optuna"]


def test_sweep_jobs_are_labelled_and_keep_their_own_output(tmp_path):
    out = subprocess.run(
        [sys.executable, "train.py", "-m", *TINY_WALK, "learner.alpha=0.1,0.3",
         f"hydra.sweep.dir={tmp_path}"], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    lines = [line for line in out.stdout.splitlines() if "final RMS error" in line]
    assert sorted(line.split("]")[0] for line in lines) == ["[job 0", "[job 1"]
    for job in (0, 1):
        log = (tmp_path / str(job) / "train.log").read_text()
        assert "final RMS error" in log and "[job" not in log
    # the basic launcher's sweep ends with its table too (tests/test_sweeps.py: joblib's)
    table = (tmp_path / "sweep_summary.csv").read_text().splitlines()
    assert table[0] == "job,learner.alpha,objective,status,overrides,dir"
    assert [row.split(",")[:2] + row.split(",")[3:4] for row in table[1:]] == [
        ["0", "0.1", "ok"], ["1", "0.3", "ok"]]
    assert f"sweep summary: {tmp_path / 'sweep_summary.csv'}\n" in out.stdout


def test_a_single_run_keeps_its_console_output_in_train_log(monkeypatch, capsys, tmp_path):
    code, out, _ = cli(monkeypatch, capsys, tmp_path, *TINY_PENDULUM, "logger.progress_every=1",
                       "+learner.eta=5")
    assert code == 2
    assert "learner.eta=5: task ct does not read" in (tmp_path / "train.log").read_text()
    code, out, _ = cli(monkeypatch, capsys, tmp_path, *TINY_PENDULUM, "logger.progress_every=1")
    log = (tmp_path / "train.log").read_text()
    assert code == 0 and "trial    2/2 | success" in log and "success_rate" in log
    assert f"summary: {tmp_path / 'summary.json'}" in log
