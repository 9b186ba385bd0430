"""A resumed run continues in its own directory (issue 34): one run, one directory, one
TensorBoard run; ``train.resume_in_place`` sets ``hydra.run.dir`` for it."""

import csv
import re
import subprocess
import sys
from pathlib import Path

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

import train

ROOT = Path(__file__).resolve().parents[1]
TINY = ["population=2", "env.trial_time=1.0", "logger.figures=false", "trainer.compile=false",
        "eval.every=1"]


def test_resume_in_place_points_hydra_at_the_checkpoints_directory():
    argv = train.resume_in_place(["trials=4", "resume=/r/a b/checkpoint.pt"])
    assert argv[:3] == ["trials=4", "resume=/r/a b/checkpoint.pt", "hydra.run.dir='/r/a b'"]
    assert re.fullmatch(r"hydra\.output_subdir=\.hydra/resume-\d{8}-\d{6}", argv[3]), argv
    assert train.resume_in_place(["resume=r/it's/best.pt"])[-2] == "hydra.run.dir='r/it\\'s'"
    assert train.resume_in_place(["resume=/r/checkpoint.pt", "hydra.output_subdir=x"])[-1] == \
        "hydra.run.dir='/r'"
    for argv in (["trials=4"], ["resume=null"], ["-m", "resume=/r/checkpoint.pt"],
                 ["resume=/r/checkpoint.pt", "hydra.run.dir=/elsewhere"]):
        assert train.resume_in_place(argv) == argv


def test_a_resumed_run_writes_into_its_own_directory(tmp_path):
    """Two trials, then resumed to four from a directory elsewhere: everything is in the first
    run's directory (progress.csv appended, the console log, one TensorBoard run), nothing in
    the working directory."""
    run, here = tmp_path / "run", tmp_path / "here"
    here.mkdir()
    command = [sys.executable, str(ROOT / "train.py"), *TINY]
    first = subprocess.run([*command, "trials=2", f"hydra.run.dir={run}"], capture_output=True,
                           text=True, cwd=here, timeout=120)
    assert first.returncode == 0, first.stderr
    second = subprocess.run([*command, "trials=4", f"resume={run / 'checkpoint.pt'}"],
                            capture_output=True, text=True, cwd=here, timeout=120)
    assert second.returncode == 0, second.stderr
    assert f"at trial 2, env step 100; writing into its run directory {run}" in second.stdout
    assert list(here.iterdir()) == []                      # no outputs/DATE/TIME of its own
    with open(run / "progress.csv", newline="") as fh:
        found = [(r["kind"], r["trial"]) for r in csv.DictReader(fh)]
    assert found == [(kind, str(k)) for k in range(1, 5) for kind in ("trial", "eval")]
    log = (run / "train.log").read_text()
    assert "trial    2/2" in log and "trial    4/4" in log
    assert [p for p in (run / "tb").iterdir() if p.is_dir()] == []     # one TensorBoard run
    acc = EventAccumulator(str(run / "tb"), size_guidance={"scalars": 0})
    acc.Reload()
    assert [e.step for e in acc.Scalars("charts/t_up")] == [1, 2, 3, 4]
    assert "resume=" not in (run / ".hydra" / "overrides.yaml").read_text()   # the run's own
    (resumed,) = (run / ".hydra").glob("resume-*")
    assert "resume=" in (resumed / "overrides.yaml").read_text()


def test_a_refused_resume_leaves_the_runs_config_as_it_was(tmp_path):
    """A resume that does not match its checkpoint is refused, and the run's ``.hydra/`` (what
    evaluate, the export and the printed resume command read) is byte-identical after it."""
    run = tmp_path / "run"
    command = [sys.executable, str(ROOT / "train.py"), *TINY]
    first = subprocess.run([*command, "trials=2", f"hydra.run.dir={run}"], capture_output=True,
                           text=True, cwd=tmp_path, timeout=120)
    assert first.returncode == 0, first.stderr
    before = {p.name: p.read_bytes() for p in (run / ".hydra").glob("*.yaml")}
    refused = subprocess.run([sys.executable, str(ROOT / "train.py"), "trials=4",
                              f"resume={run / 'checkpoint.pt'}"], capture_output=True,
                             text=True, cwd=tmp_path, timeout=120)
    assert refused.returncode == 2, refused.stderr
    assert {p.name: p.read_bytes() for p in (run / ".hydra").glob("*.yaml")} == before
