"""``torch_ctrl.io.ProgressCSV``: a run's progress.csv, a row at a time (issue 34)."""

import csv
import math
import os

import pytest

from torch_ctrl.io import ProgressCSV


def read(path):
    with open(path, newline="") as fh:
        return list(csv.reader(fh))


def test_the_header_comes_from_the_first_row_and_later_rows_may_leave_cells_empty(tmp_path):
    path = tmp_path / "sub" / "progress.csv"
    progress = ProgressCSV(path)
    progress.write({"env_steps": 100, "trial": 1, "t_up": 0.5})
    assert read(path) == [["env_steps", "trial", "t_up"], ["100", "1", "0.5"]]  # on disk now
    progress.write({"trial": 2, "t_up": None, "env_steps": 200})
    progress.write({"env_steps": 300, "t_up": math.nan})
    assert read(path)[2:] == [["200", "2", ""], ["300", "", ""]]
    with pytest.raises(ValueError, match=r"columns \['eval_t_up'\] are not in its header"):
        progress.write({"env_steps": 400, "eval_t_up": 1.0})


def test_fields_fix_the_columns_and_a_resumed_run_appends_under_the_files_header(tmp_path):
    path = tmp_path / "progress.csv"
    ProgressCSV(path, ["kind", "env_steps", "eval"]).write({"kind": "trial", "env_steps": 1})
    again = ProgressCSV(path)                      # a resumed run: the file's own header
    assert again.fields == ["kind", "env_steps", "eval"]
    again.write({"kind": "eval", "env_steps": 2, "eval": 0.25})
    assert read(path) == [["kind", "env_steps", "eval"], ["trial", "1", ""],
                          ["eval", "2", "0.25"]]
    with pytest.raises(ValueError, match="has the columns"):
        ProgressCSV(path, ["kind", "trial"])


def test_rewind_drops_the_rows_after_a_point_in_column_order(tmp_path):
    path = tmp_path / "progress.csv"
    progress = ProgressCSV(path, ["kind", "env_steps", "trial"])
    for row in [("trial", 100, 1), ("trial", 200, 2), ("eval", 200, 2), ("trial", 200, 3),
                ("trial", 300, 4)]:
        progress.write(dict(zip(progress.fields, row)))
    assert progress.rewind({"env_steps": 200, "trial": 2}) == 2    # (200, 3) and (300, 4)
    assert [r["trial"] for r in progress.rows()] == ["1", "2", "2"]
    assert progress.rewind({"env_steps": 200, "trial": 2}) == 0
    progress.write({"kind": "trial", "env_steps": 300, "trial": 3})
    assert [r["env_steps"] for r in progress.rows()] == ["100", "200", "200", "300"]
    with pytest.raises(ValueError, match="no columns"):
        progress.rewind({"iteration": 1})
    assert ProgressCSV(tmp_path / "none.csv").rewind({"env_steps": 0}) == 0


def test_the_file_is_readable_as_the_umask_allows(tmp_path):
    old = os.umask(0o022)
    try:
        path = tmp_path / "progress.csv"
        progress = ProgressCSV(path)
        progress.write({"a": 1})
        assert path.stat().st_mode & 0o777 == 0o644
        progress.write({"a": 2})
        progress.rewind({"a": 1})                    # rewritten atomically: the same mode
        assert path.stat().st_mode & 0o777 == 0o644
    finally:
        os.umask(old)
