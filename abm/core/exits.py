"""How an ``abm`` process ends: Ctrl+C while the command starts, and threads a model leaves.

The command's imports (``abm`` itself, then Mesa, scipy, pandas) take seconds, before
``abm.cli.main`` and its handlers run; :func:`guard_start`, run when this module is imported
(the first import of ``abm``'s package), makes Ctrl+C in that time the command's one line
and exit code 130, as it is later. A user's model that starts a non-daemon thread and never
stops it would keep the process alive after its results are written: :func:`exit_past_threads`
ends the command anyway (one line names the threads), and :func:`end_workers_past_threads`
does the same for the pool workers of the processes engine. It imports nothing heavy.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections import Counter
from pathlib import Path

#: What Ctrl+C prints and the exit code it gives (128 + SIGINT, as a shell reports it).
INTERRUPTED = "abm: interrupted"
EXIT_INTERRUPTED = 130
#: Seconds the command waits for threads left running before it exits without them.
THREAD_GRACE = 3.0
#: The modules ``python -m`` runs as the ``abm`` command (the console script runs abm.cli's).
COMMAND_MODULES = ("abm", "abm.cli")


def started_as_command() -> bool:
    """Whether this process is the ``abm`` command: its console script or ``python -m abm``
    (or ``abm.cli``) as the interpreter was started (``sys.orig_argv``), not a session, a
    test or a worker process that imports ``abm`` (a spawned worker is given the parent's
    ``sys.argv``, never its ``orig_argv``)."""
    argv = list(getattr(sys, "orig_argv", []))[1:]
    takes_value = {"-X", "-W", "--check-hash-based-pycs"}
    i = 0
    while i < len(argv):
        arg = argv[i]
        if arg == "-m":
            return i + 1 < len(argv) and argv[i + 1] in COMMAND_MODULES
        if arg.startswith("-m"):
            return arg[2:] in COMMAND_MODULES
        if arg in takes_value:
            i += 2
            continue
        if arg == "-" or arg.startswith("-c"):
            return False  # stdin or -c: another program
        if not arg.startswith("-"):  # a script: the console script is named abm
            return Path(arg).name in ("abm", "abm.exe", "abm-script.py")
        i += 1
    return False


def _interrupted_at_start(signum: int, frame: object) -> None:
    os.write(2, (INTERRUPTED + "\n").encode())
    os._exit(EXIT_INTERRUPTED)


def guard_start() -> None:
    """In the ``abm`` command only: until :func:`started` runs, Ctrl+C prints
    :data:`INTERRUPTED` and exits with code 130 at once (nothing has been done yet)."""
    if started_as_command() and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        with contextlib.suppress(ValueError):  # not the main thread: leave it alone
            signal.signal(signal.SIGINT, _interrupted_at_start)


def started() -> None:
    """The command's own handlers are in place: Ctrl+C raises KeyboardInterrupt again (and
    one that lands inside a C callback reaches the command too: :func:`_unraisable`)."""
    if signal.getsignal(signal.SIGINT) is _interrupted_at_start:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if started_as_command() and sys.unraisablehook is not _unraisable:
        global _previous_unraisable
        _previous_unraisable = sys.unraisablehook
        sys.unraisablehook = _unraisable


_previous_unraisable = sys.unraisablehook


def _unraisable(args: object) -> None:
    """Ctrl+C that lands while C code runs a Python callback (numba's compiler and cache
    call back through ctypes) cannot leave the callback: Python would print "Exception
    ignored ... KeyboardInterrupt" with a traceback and carry on with the work. The press is
    given back to the main thread instead (a SIGINT sent to it again), so the command stops
    with its one line and exit code 130, as at any other moment; anything else goes to the
    hook that was in place. It is given back a moment later, from another thread: raised at
    once it would land in this hook, which cannot raise either."""
    exc_type = getattr(args, "exc_type", None)
    if exc_type is not None and issubclass(exc_type, KeyboardInterrupt):
        threading.Thread(target=_interrupt_main_soon, name="abm-interrupt", daemon=True).start()
        return
    _previous_unraisable(args)  # type: ignore[arg-type]


def _interrupt_main_soon() -> None:
    import time

    time.sleep(REDELIVER_DELAY)  # past the hook's return (and the thread's start)
    # a real SIGINT, so that a main thread blocked in a wait wakes to it
    signal.pthread_kill(threading.main_thread().ident, signal.SIGINT)


#: Seconds after which a Ctrl+C swallowed by a C callback is given back to the main thread.
REDELIVER_DELAY = 0.02


def finish(code: int) -> int:
    """The command's work is done with exit ``code``: from here Ctrl+C is ignored, so a
    press as the command exits cannot turn a finished run into a death by SIGINT (Python
    restores SIGINT's default action while it finalizes, unless it is ignored). The flag by
    which CPython 3.12 reports an interrupt under ``python -m`` even after the command caught
    it (``unhandled_keyboard_interrupt``, set when a string ``exec``, such as a dataclass or a
    namedtuple being built, ends in KeyboardInterrupt) is cleared: the next string eval resets
    it. Then the command ends past threads a model left running (:func:`exit_past_threads`)."""
    with contextlib.suppress(ValueError):  # not the main thread
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    exec("None")  # clears the flag: CPython resets it at the start of every string eval
    exit_past_threads(code)
    return code


def threads_left() -> list[threading.Thread]:
    """The live non-daemon threads besides the main one (what Python waits for at exit)."""
    main = threading.main_thread()
    return [t for t in threading.enumerate() if t is not main and not t.daemon and t.is_alive()]


def exit_past_threads(code: int, grace: float = THREAD_GRACE) -> None:
    """End the command with ``code`` now if threads it did not start still run after
    ``grace`` seconds (one line names them); return if there are none."""
    import time

    left = threads_left()
    deadline = time.monotonic() + grace
    try:
        for thread in left:
            thread.join(max(0.0, deadline - time.monotonic()))
    except KeyboardInterrupt:  # Ctrl+C while waiting: stop waiting
        code = EXIT_INTERRUPTED
    left = [t for t in left if t.is_alive()]
    if not left:
        return
    counts = Counter(t.name for t in left)
    names = ", ".join(n if k == 1 else f"{n} x{k}" for n, k in list(counts.items())[:5])
    names += ", ..." if len(counts) > 5 else ""
    with contextlib.suppress(Exception):
        sys.stdout.flush()
    print(
        f"abm: the model left {len(left)} thread(s) running ({names}); exiting without "
        "waiting for them",
        file=sys.stderr,
    )
    with contextlib.suppress(Exception):
        sys.stderr.flush()
    os._exit(code)


def _end_worker() -> None:
    if threads_left():
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.flush()
        os._exit(0)


def end_workers_past_threads() -> None:
    """In a pool worker: when the pool shuts it down, the worker exits even if a model
    left non-daemon threads running (it has sent every result by then). Runs as the last
    of multiprocessing's exit finalizers, before Python would wait for the threads."""
    from multiprocessing import util

    util.Finalize(None, _end_worker, exitpriority=-1000)


guard_start()  # on import: abm/__init__.py imports this module before anything heavy
