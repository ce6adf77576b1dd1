"""Child processes that die with this one: compiler calls and probe processes.

A build starts ``gcc`` (which starts ``cc1`` and ``as``) and a probe process.  If this Python process is
killed (``kill -9``, an out-of-memory kill, a closed terminal) or interrupted (Ctrl-C, SIGTERM), none of them
may keep running: a compile of the robot's Jacobian runs for a minute and needs up to 2 GB.  Killing only the
direct child is not enough (``cc1`` survives a SIGKILL of its ``gcc`` driver), so every command runs as

* the leader of its own process group (``start_new_session``), so that one ``killpg`` reaches the compiler
  driver and everything it started;
* under a small ``sh`` watcher holding the read end of a *lifeline* pipe whose only write end is in this
  process.  When this process dies, however it dies, the kernel closes the write end; the watcher's ``read``
  returns end-of-file and it kills the group (SIGTERM, so that ``gcc`` removes its temporary files, then
  SIGKILL one second later).  This needs no code in the dying process and no ``preexec_fn`` (unsafe with
  the threads that run the compiler calls in parallel).

:func:`run` also kills the group itself when the waiting thread is interrupted; :func:`kill_all` kills every
live command (the main thread calls it when Ctrl-C arrives while worker threads wait on compilers).
:func:`terminate_unwinds` turns SIGTERM/SIGHUP into an exception during a build, so that ``finally`` blocks
remove the temporary build directory, then ends the process by the same signal.
"""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from contextlib import contextmanager

__all__ = ["run", "kill_all", "terminate_unwinds", "Terminated"]

_LOCK = threading.Lock()
_LIFELINE: tuple[int, int] | None = None  # (read end, write end) of this process's lifeline pipe
_LIVE: set[subprocess.Popen] = set()
_GRACE_S = 1.0  # between SIGTERM (gcc removes its temporary files) and SIGKILL of a process group

_WATCHER = """(
  trap '' TERM
  read _ < /dev/fd/{fd}
  kill -TERM 0; sleep {grace}; kill -KILL 0
) </dev/null >/dev/null 2>&1 &
watcher=$!
"$@"
status=$?
kill -KILL $watcher 2>/dev/null
exit $status
"""


def _lifeline() -> int | None:
    """The read end of the lifeline pipe (created on first use); None where ``/dev/fd`` is missing."""
    global _LIFELINE
    with _LOCK:
        if _LIFELINE is None and os.path.isdir("/dev/fd"):
            _LIFELINE = os.pipe()  # both ends close-on-exec: only the watchers get the read end (pass_fds)
        return None if _LIFELINE is None else _LIFELINE[0]


def _forget_lifeline_after_fork() -> None:
    """In a forked child: drop the parent's lifeline (the parent's watchers must see the parent's death,
    not wait for this child's) and forget the parent's commands."""
    global _LIFELINE
    if _LIFELINE is not None:
        for fd in _LIFELINE:
            try:
                os.close(fd)
            except OSError:
                pass
    _LIFELINE = None
    _LIVE.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_lifeline_after_fork)


def _kill_group(proc: subprocess.Popen) -> None:
    """SIGTERM to the command's process group, SIGKILL after the grace time (reaches the watcher too)."""
    try:
        os.killpg(proc.pid, signal.SIGTERM)
    except (ProcessLookupError, PermissionError):
        return
    try:
        proc.wait(timeout=_GRACE_S)
    except subprocess.TimeoutExpired:
        pass
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


def run(cmd: list[str], cwd=None, *, input: str | None = None, timeout: float | None = None, env=None
        ) -> subprocess.CompletedProcess:
    """Run ``cmd`` (text output captured) so that it and its children die with this process.

    The return code is the command's own; a command killed by signal ``s`` gives ``128 + s`` (as a shell
    reports it).  Raises :class:`subprocess.TimeoutExpired` after killing the group if ``timeout`` passes,
    :class:`OSError` if the command cannot start."""
    fd = _lifeline()
    if fd is None:
        argv, pass_fds = list(cmd), ()
    else:
        argv, pass_fds = ["/bin/sh", "-c", _WATCHER.format(fd=fd, grace=_GRACE_S), "sh", *cmd], (fd,)
    proc = subprocess.Popen(argv, cwd=cwd, stdin=subprocess.PIPE if input is not None else subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, pass_fds=pass_fds,
                            start_new_session=True, env=env)
    with _LOCK:
        _LIVE.add(proc)
    try:
        out, err = proc.communicate(input=input, timeout=timeout)
    except BaseException:  # a timeout, Ctrl-C or SIGTERM while waiting: the command must not outlive us
        _kill_group(proc)
        try:
            proc.communicate(timeout=5)
        except (subprocess.TimeoutExpired, ValueError, OSError):
            pass
        raise
    finally:
        with _LOCK:
            _LIVE.discard(proc)
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)


def kill_all() -> None:
    """Kill every command started by :func:`run` that is still running (their waiting threads then see a
    non-zero return code)."""
    with _LOCK:
        live = list(_LIVE)
    for proc in live:
        if proc.poll() is None:
            _kill_group(proc)


class Terminated(BaseException):
    """SIGTERM or SIGHUP arrived during a build (raised in the main thread so that cleanup runs)."""

    def __init__(self, signum: int):
        super().__init__(f"terminated by {signal.Signals(signum).name}")
        self.signum = signum


@contextmanager
def terminate_unwinds():
    """During the block, SIGTERM and SIGHUP raise :class:`Terminated` in the main thread (``finally`` blocks
    remove temporary files); at the end of the block the process is then ended by the same signal, as its
    default action would have.  Only where the signal has its default action (an application's own handler
    is left alone) and only in the main thread (elsewhere Python cannot install handlers)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    ours = []

    def handler(signum, frame):
        raise Terminated(signum)

    for sig in (signal.SIGTERM, getattr(signal, "SIGHUP", None)):
        if sig is not None and signal.getsignal(sig) is signal.SIG_DFL:
            signal.signal(sig, handler)
            ours.append(sig)
    try:
        yield
    except Terminated as exc:
        for sig in ours:
            signal.signal(sig, signal.SIG_DFL)
        ours.clear()
        os.kill(os.getpid(), exc.signum)  # default action: the process ends here
        time.sleep(1.0)
        raise
    finally:
        for sig in ours:
            signal.signal(sig, signal.SIG_DFL)
