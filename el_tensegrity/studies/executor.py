"""The executor interface of the studies: how sweeps and Monte-Carlo studies hand their independent tasks to
any :class:`concurrent.futures.Executor` (a local process pool by default, :class:`SerialExecutor` for
debugging, a ``dask.distributed`` client's ``get_executor()`` for a cluster) and collect the results.

:func:`run_tasks` is the one loop: submit every task, take the results as they complete, turn a task that
raised (e.g. a worker that died) into an error record instead of aborting the study, count errors on the
progress bar, optionally stop at a wall-clock timeout (the tasks not finished by then are cancelled and
reported as missing by the caller).  A task's record is a ``dict``; a truthy ``"error"`` entry marks it as
failed.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
from typing import Callable, Mapping

from ..progress import progress_bar

__all__ = ["SerialExecutor", "default_executor", "run_tasks"]


class SerialExecutor(cf.Executor):
    """An executor that runs each task at ``submit`` in the calling process (for debugging and as the
    reference of the executor-independence test)."""

    def submit(self, fn, /, *args, **kwargs):
        """Run ``fn(*args, **kwargs)`` now and return a completed future holding its result or exception."""
        fut = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - delivered through the future, like any executor
            fut.set_exception(exc)
        return fut


def default_executor(max_workers: int) -> cf.ProcessPoolExecutor:
    """A local process pool of ``max_workers`` workers, forked where the platform allows it (the workers then
    inherit the parent's built model and loaded compiled library instead of rebuilding them)."""
    methods = mp.get_all_start_methods()
    ctx = mp.get_context("fork") if "fork" in methods else None
    return cf.ProcessPoolExecutor(max_workers=max_workers, mp_context=ctx)


def run_tasks(executor, tasks: Mapping[int, tuple], *, label: str, unit: str, progress: bool = True,
              total: int | None = None, already_done: int = 0, timeout: float | None = None,
              error_record: Callable[[int, BaseException], dict] | None = None,
              on_record: Callable[[int, dict], None] | None = None) -> tuple[dict, int, bool]:
    """Run ``tasks`` (``{index: (fn, *args)}``) through ``executor``; return ``(records, n_errors, timed_out)``
    with ``records[index]`` the task's result dict.

    ``total`` (default ``len(tasks)``) and ``already_done`` size the progress bar (a resumed study shows the
    reused tasks as done).  ``timeout`` (s, None = none): at that wall-clock time the remaining futures are
    cancelled and ``timed_out`` is True; their indices are absent from ``records``.  ``error_record(i, exc)``
    builds the record of a task that raised (default ``{"error": "Type: message"}``); ``on_record(i, rec)`` is
    called for every record as it arrives (e.g. to write it to disk, so nothing is lost on a crash)."""
    total = len(tasks) if total is None else total
    records: dict = {}
    n_err = 0
    timed_out = False
    with progress_bar(total, label, enabled=progress, unit=unit) as bar:
        if already_done:
            bar.update(already_done)
        futs = {executor.submit(*call): i for i, call in tasks.items()}
        try:
            for fut in cf.as_completed(futs, timeout=timeout):
                i = futs[fut]
                try:
                    rec = fut.result()
                except Exception as exc:  # noqa: BLE001 - e.g. a worker died: one failed task, not a failed study
                    rec = error_record(i, exc) if error_record else {"error": f"{type(exc).__name__}: {exc}"}
                records[i] = rec
                if on_record is not None:
                    on_record(i, rec)
                if rec.get("error"):
                    n_err += 1
                    bar.set_postfix(errors=n_err, refresh=False)
                bar.update(1)
        except cf.TimeoutError:  # the wall-clock limit of the caller
            timed_out = True
            for fut in futs:
                fut.cancel()
    return records, n_err, timed_out
