"""Atomic writes: readers see the old file or the new one; a failure leaves the old file and no temp file."""

import json
import os

import pytest

from el_tensegrity.io import atomic_path, write_json_atomic, write_text_atomic


def test_replace_keeps_mode_and_leaves_no_temp(tmp_path):
    f = tmp_path / "a.txt"
    f.write_text("old")
    os.chmod(f, 0o600)
    write_text_atomic(f, "new")
    assert f.read_text() == "new"
    assert (f.stat().st_mode & 0o777) == 0o600
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_failure_keeps_old_file(tmp_path):
    f = tmp_path / "a.json"
    write_json_atomic(f, {"x": 1})
    with pytest.raises(RuntimeError, match="disk on fire"):
        with atomic_path(f) as tmp:
            tmp.write_text("half a fi")
            raise RuntimeError("disk on fire")
    assert json.loads(f.read_text()) == {"x": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]


def test_json_writes_nan_as_null(tmp_path):
    import numpy as np

    write_json_atomic(tmp_path / "n.json", {"x": float("nan"), "y": np.float64(2.5), "z": np.array([1, np.inf])})
    assert json.loads((tmp_path / "n.json").read_text()) == {"x": None, "y": 2.5, "z": [1.0, None]}


def test_creates_parent_folders(tmp_path):
    write_text_atomic(tmp_path / "a" / "b" / "c.txt", "x")
    assert (tmp_path / "a" / "b" / "c.txt").read_text() == "x"
