"""One progress display for long work — compilation, sweeps, Monte-Carlo runs, simulations, OCP iterations.

Built on `tqdm <https://tqdm.github.io>`_ (one well-kept library instead of home-made bars), always on
stderr so that stdout stays a clean result stream:

* :func:`progress_bar` — a counted bar (``n/total``, rate, ETA) for work made of items (sweep points,
  Monte-Carlo jumps, optimiser iterations); ``postfix`` fields show running figures (errors, objective);
* :func:`activity` — one line for a single long step of unknown length (compiling a library): what is done,
  the elapsed seconds while it runs (on a terminal), then ``done in … s`` or ``FAILED after … s``.

Both are no-ops with ``enabled=False``.  On a non-terminal stream (CI logs, pipes) the bar is refreshed at
most every ``mininterval`` seconds, so logs stay short.
"""

from __future__ import annotations

import sys
import threading
import time
from contextlib import contextmanager

__all__ = ["progress_bar", "activity", "PREFIX"]

#: Prefix of every progress line, so users can tell the package's messages from others'.
PREFIX = "el_tensegrity"


def _is_tty(stream) -> bool:
    return bool(getattr(stream, "isatty", None)) and stream.isatty()


@contextmanager
def progress_bar(total: int | None, desc: str, *, enabled: bool = True, unit: str = "it", stream=None):
    """A tqdm bar on ``stream`` (default stderr); yields the bar (``update(n)``, ``set_postfix(...)``).

    With ``enabled=False`` a disabled bar is yielded (the same calls, no output)."""
    from tqdm.auto import tqdm

    stream = sys.stderr if stream is None else stream
    tty = _is_tty(stream)
    bar = tqdm(total=total, desc=f"{PREFIX}: {desc}", unit=unit, file=stream, disable=not enabled,
               dynamic_ncols=tty, mininterval=0.2 if tty else 5.0, leave=True,
               ascii=not tty)
    try:
        yield bar
    finally:
        bar.close()


@contextmanager
def activity(text: str, *, enabled: bool = True, stream=None):
    """One line for one long step: ``el_tensegrity: <text> ...`` then ``... done in 12.3 s`` (or
    ``FAILED after 12.3 s`` when the block raises).  On a terminal a tqdm ticker shows the elapsed time."""
    from tqdm.auto import tqdm

    stream = sys.stderr if stream is None else stream
    if not enabled:
        yield
        return
    tty = _is_tty(stream)
    t0 = time.perf_counter()
    head = f"{PREFIX}: {text} ..."
    if tty:
        bar = tqdm(total=None, desc=head, bar_format="{desc} {elapsed}", file=stream, leave=False)
        stop = threading.Event()

        def tick():
            while not stop.wait(1.0):
                bar.refresh()

        thread = threading.Thread(target=tick, daemon=True)
        thread.start()
    else:
        stream.write(head + "\n")
        stream.flush()
    ok = False
    try:
        yield
        ok = True
    finally:
        if tty:
            stop.set()
            thread.join()
            bar.close()
        dt = time.perf_counter() - t0
        stream.write(f"{head} {'done in' if ok else 'FAILED after'} {dt:.1f} s\n")
        stream.flush()
