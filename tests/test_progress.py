"""The one progress display (tqdm-based): start and end lines, failures reported, disabled = silent."""

import io

import pytest

from el_tensegrity.progress import activity, progress_bar


def test_activity_reports_done_and_failed():
    s = io.StringIO()
    with activity("compiling thing", stream=s):
        pass
    assert s.getvalue().startswith("el_tensegrity: compiling thing ...\n")
    assert "done in" in s.getvalue()
    s = io.StringIO()
    with pytest.raises(RuntimeError):
        with activity("compiling other", stream=s):
            raise RuntimeError("x")
    assert "compiling other ... FAILED after" in s.getvalue()


def test_disabled_is_silent():
    s = io.StringIO()
    with activity("x", enabled=False, stream=s):
        pass
    with progress_bar(3, "y", enabled=False, stream=s) as bar:
        bar.update(3)
    assert s.getvalue() == ""


def test_bar_counts_to_total():
    s = io.StringIO()
    with progress_bar(4, "sweep", stream=s, unit="point") as bar:
        for _ in range(4):
            bar.update(1)
        assert bar.n == 4
    assert "4/4" in s.getvalue() and "el_tensegrity: sweep" in s.getvalue()
