"""Every command in a shell block of README.md and docs/*.md runs as documented (issue 23).

Cheap by design (the suite must stay short on 2 cores):

- every ``python train.py ...`` is composed with its overrides (Hydra's own groups and keys
  included, so a missing plugin such as ``hydra/launcher=joblib`` fails here) and validated by
  its task, the path ``train.py`` takes before it builds anything; a sweep (``-m``) is composed
  with the first value of each swept key; placeholders (``outputs/<run>/checkpoint.pt``, ``...``)
  stand for a tiny trained run's checkpoint;
- a handful of the quickest are executed (``EXECUTED``), in-process, and must exit 0;
- ``python -m torch_ctrl.export`` runs on the tiny run's checkpoint;
- ``python benchmarks/X.py --flag ...``: the script exists and defines every flag given;
- ``tensorboard``: the executable is installed;
- everything else is listed in ``NOT_RUN`` with the reason, and a documented command that is
  neither run nor listed fails the test (a new command needs a decision).
"""

from __future__ import annotations

import re
import shlex
import shutil
import sys
from pathlib import Path

import pytest
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import IntervalSweep
from omegaconf import OmegaConf

import train
from tests.conftest import CONF, make_cfg
from torch_ctrl import experiments
from torch_ctrl.export import main as export_main

ROOT = Path(CONF).parent
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
PREFIXES = ("python ", "python3 ", "tensorboard ", "pip ", "MPLBACKEND=")
NOT_SHELL = ("python", "yaml", "text", "json")           # fences whose lines are not commands
PLACEHOLDER = re.compile(r"outputs/(<[^>]+>/)+checkpoint\.pt|\.\.\.")
TINY = ["population=2", "trials=2", "env.trial_time=1.0", "logger=none"]
# executed in-process, each a few seconds at most (``/tmp/r1`` becomes a temporary directory)
EXECUTED = {
    "python train.py --help",
    "python train.py experiment=random_walk_q --cfg job --resolve",
    "python train.py population=2 trials=2 env.trial_time=1.0 logger=none learner.tau_v=2.0 "
    "hydra.run.dir=/tmp/r1",
    "python train.py population=2 env.trial_time=1.0 learner.tau_v=2.0 trials=4 logger=none "
    "resume=/tmp/r1/checkpoint.pt",
}
# documented commands that are composed and validated (train.py) or not run at all, and why
NOT_RUN = [
    (r"^python3 -m venv", "a fresh virtual environment and pip install (network; CI does it)"),
    (r"-m pytest", "the test suite itself"),
    (r"^python train\.py -m", "a sweep: several full runs (composed and validated with the first "
                              "value of each swept key)"),
    (r"resume=/tmp/r1/checkpoint\.pt$", "docs/cli.md's mismatch example: exits 2 by design"),
    (r"experiment=docking|docking_", "a docking run: 10,000 simulated s, minutes"),
    (r"experiment=cartpole_swingup|env=cartpole", "a cart-pole run: 16 learners, 300 trials"),
    (r"experiment=som_figures", "figures 4.1-4.5: about 7 s and more"),
    (r"experiment=random_walk", "100 learners x 1000 episodes: 3 to 12 s each"),
    (r"env=custom", "a placeholder: a plant class of your own (docs/plants.md's tutorial)"),
    (r"evaluate\.checkpoint=|resume=outputs/", "needs a trained run (validated with a tiny "
                                               "run's checkpoint)"),
    (r"^python train\.py( |$)", "a pendulum training run: 20 trials or more, 30 s to minutes"),
    (r"^python benchmarks/", "a benchmark: minutes to hours (its flags are checked)"),
    (r"^tensorboard ", "a server (its executable is checked)"),
]


def shell_commands(path: Path) -> list[tuple[str, str]]:
    """``(where, command)`` of every command line in the shell fences of ``path``: lines joined
    across a trailing ``\\``, comments dropped."""
    out, inside, lang, pending = [], False, "", ""
    for n, line in enumerate(path.read_text().splitlines(), 1):
        fence = re.match(r"^\s*```(\w*)", line)
        if fence:
            inside, lang = not inside, fence.group(1)
            continue
        if not inside or lang in NOT_SHELL:
            continue
        text = pending + line.strip()
        if text.endswith("\\"):
            pending = text[:-1] + " "
            continue
        pending = ""
        if text.startswith(PREFIXES):
            words = shlex.split(text, comments=True)
            out.append((f"{path.name}:{n}", shlex.join(words)))
    return out


def unique(commands: list[tuple[str, str]]) -> list[tuple[str, str]]:
    """Each command once, where it first appears."""
    seen: dict[str, str] = {}
    for where, command in commands:
        seen.setdefault(command, where)
    return [(where, command) for command, where in seen.items()]


COMMANDS = unique([c for p in DOCS for c in shell_commands(p)])
TRAIN = [c for c in COMMANDS if c[1].startswith("python train.py")]
FLAGS = ("-m", "--multirun", "--help", "--cfg", "job", "--resolve", "--hydra-help")


def ids(commands: list[tuple[str, str]]) -> list[str]:
    return [where for where, _ in commands]


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> Path:
    """A tiny pendulum run's checkpoint, beside the ``.hydra/config.yaml`` train.py writes."""
    run = tmp_path_factory.mktemp("run")
    train.train(make_cfg(*TINY), run)
    (run / ".hydra").mkdir()
    OmegaConf.save(make_cfg(*TINY), run / ".hydra" / "config.yaml")
    return run / "checkpoint.pt"


def first_values(overrides: list[str]) -> list[str]:
    """A sweep's overrides with each swept key at its first value (an interval at its start)."""
    out = []
    for o in OverridesParser.create().parse_overrides(overrides):
        if not o.is_sweep_override():
            out.append(o.input_line)
        elif isinstance(o.value(), IntervalSweep):
            out.append(f"{o.get_key_element()}={o.value().start}")
        else:
            out.append(f"{o.get_key_element()}={next(iter(o.sweep_string_iterator()))}")
    return out


def overrides_of(command: str, checkpoint: Path) -> list[str]:
    """The overrides of a ``python train.py`` command, placeholders replaced by ``checkpoint``,
    Hydra's flags dropped, a sweep at its first values."""
    words = shlex.split(command)[2:]
    sweep = "-m" in words or "--multirun" in words
    words = [placed(w, checkpoint) for w in words if w not in FLAGS]
    return first_values(words) if sweep else words


def placed(word: str, checkpoint: Path) -> str:
    """``word`` (``key=value`` or a positional argument) with a placeholder value replaced by
    ``checkpoint``."""
    key, eq, value = word.rpartition("=")
    return f"{key}{eq}{checkpoint}" if PLACEHOLDER.fullmatch(value) else word


def not_run_reason(command: str) -> str | None:
    return next((why for pattern, why in NOT_RUN if re.search(pattern, command)), None)


def test_the_docs_hold_the_commands_this_test_knows():
    found = {c for _, c in COMMANDS}
    assert len(TRAIN) >= 30
    assert EXECUTED <= found, EXECUTED - found              # an executed command left the docs


@pytest.mark.parametrize("where, command", TRAIN, ids=ids(TRAIN))
def test_every_documented_train_command_composes_and_validates(where, command, checkpoint):
    if "env=custom" in command:
        pytest.skip("a placeholder: a plant class of your own")
    overrides = overrides_of(command, checkpoint)
    if any(o.startswith("resume=") for o in overrides) and "/tmp/r1" in command:
        pytest.skip("docs/cli.md's resume pair: executed below")
    experiments.validate(make_cfg(*overrides))


@pytest.mark.parametrize("where, command", COMMANDS, ids=ids(COMMANDS))
def test_every_documented_command_is_run_or_has_a_reason(where, command):
    assert command in EXECUTED or not_run_reason(command) is not None or \
        command.startswith("python -m torch_ctrl.export"), f"{where}: {command}"


def run_train(monkeypatch, capsys, args: list[str]) -> tuple[int, str]:
    """``python train.py *args`` in-process: (exit code, stdout + stderr)."""
    monkeypatch.setattr(sys, "argv", ["train.py", "hydra/job_logging=disabled",   # before the
                                      "hydra/hydra_logging=disabled", *args])     # flags
    try:
        train.main()
        code = 0
    except SystemExit as exc:
        code = exc.code or 0
    out = capsys.readouterr()
    return code, out.out + out.err


def doc_args(command: str, tmp_path: Path) -> list[str]:
    """The arguments of a documented ``python train.py`` command, ``/tmp/r1`` in ``tmp_path``,
    into a run directory of ``tmp_path`` unless the command names one."""
    args = [a.replace("/tmp/r1", str(tmp_path / "r1")) for a in shlex.split(command)[2:]]
    if not any(a.startswith("hydra.run.dir=") for a in args):
        args.insert(0, f"hydra.run.dir={tmp_path / 'run'}")
    return args


RESUME_PAIR = sorted((c for c in EXECUTED if "/tmp/r1" in c), key=lambda c: "resume=" in c)


@pytest.mark.parametrize("command", sorted(EXECUTED - set(RESUME_PAIR)))
def test_a_quick_documented_command_exits_0(command, monkeypatch, capsys, tmp_path):
    code, out = run_train(monkeypatch, capsys, doc_args(command, tmp_path))
    assert code == 0, f"{command}: {out[-2000:]}"


def test_the_documented_resume_pair_exits_0(monkeypatch, capsys, tmp_path):
    """docs/cli.md: a run into /tmp/r1, then the resume command its mismatch message gave."""
    run, resume = RESUME_PAIR
    code, out = run_train(monkeypatch, capsys, doc_args(run, tmp_path))
    assert code == 0, out[-2000:]
    code, out = run_train(monkeypatch, capsys, doc_args(resume, tmp_path))
    assert code == 0 and "at trial 2" in out, out[-2000:]


@pytest.mark.parametrize("where, command", [c for c in COMMANDS
                                             if c[1].startswith("python -m torch_ctrl.export")],
                         ids=ids([c for c in COMMANDS
                                  if c[1].startswith("python -m torch_ctrl.export")]))
def test_the_documented_export_runs(where, command, checkpoint, tmp_path, capsys):
    args = [placed(a, checkpoint) for a in shlex.split(command)[3:]]
    args = [str(tmp_path / a) if a.endswith(".pt") and "/" not in a else a for a in args]
    export_main(args)
    assert "exported learner" in capsys.readouterr().out


BENCHMARKS = [c for c in COMMANDS if c[1].startswith("python benchmarks/")]


@pytest.mark.parametrize("where, command", BENCHMARKS, ids=ids(BENCHMARKS))
def test_a_documented_benchmark_exists_and_defines_its_flags(where, command):
    words = shlex.split(command)
    script = ROOT / words[1]
    assert script.is_file(), f"{where}: no {words[1]}"
    source = script.read_text() + (ROOT / "benchmarks" / "_common.py").read_text()
    for flag in (w for w in words[2:] if w.startswith("--")):
        assert re.search(rf"""["']{re.escape(flag)}["']""", source), f"{where}: {flag}"


def test_tensorboard_is_installed():
    assert any(c.startswith("tensorboard ") for _, c in COMMANDS)
    assert shutil.which("tensorboard") or (Path(sys.executable).parent / "tensorboard").is_file()
