"""The record of SIGINT/SIGTERM, shared by the command line and the library.

The command line's handlers (:mod:`stewart_plan.cli`) *record* the signal
(:func:`record`): compiled libraries run Python code (callbacks) inside their own calls,
and CasADi, for one, catches what the handler raises there and returns normally
("NonIpopt_Exception_Thrown").  The record is what then still stops the run:
:func:`stop_if_signalled` after such calls, and the commit of an output folder
(:mod:`stewart_plan.outputs`), which never commits once a signal has been received.
Without the command line's handlers (the library used on its own) nothing is recorded
and nothing here changes what a call does.
"""
import signal


class Terminated(BaseException):
    """Raised by the command line's SIGTERM handler, so that a terminated run unwinds
    like Ctrl-C (stage folders and temporary files removed, the previous output kept)
    and exits 143."""


#: the last SIGINT/SIGTERM the command line's handlers received (None: none)
RECEIVED: dict = {"signal": None}


def interrupt_exit(signum: int) -> tuple[str, int]:
    """How the command line reports SIGINT/SIGTERM: (word, exit code 130/143)."""
    return ("terminated" if signum == signal.SIGTERM else "interrupted"), 128 + int(signum)


def record(signum: int) -> None:
    """Note that ``signum`` arrived (called by the command line's handlers)."""
    RECEIVED["signal"] = int(signum)


def received() -> int | None:
    """The SIGINT/SIGTERM received since :func:`clear`, or None."""
    return RECEIVED["signal"]


def clear() -> None:
    RECEIVED["signal"] = None


def stop_if_signalled() -> None:
    """Deliver a recorded signal again, so that its handler stops the run now: for use
    right after a call into a library that may have swallowed what the handler raised.
    Without a recorded signal (the library used on its own), nothing happens."""
    sig = RECEIVED["signal"]
    if sig is not None:
        signal.raise_signal(sig)


def unraisable_hook(previous):
    """A ``sys.unraisablehook`` for while the command line's handlers are installed.

    A handler that runs inside a finalizer or a weakref callback (the garbage collector
    runs those between any two lines) raises where Python ignores exceptions: it
    prints "Exception ignored in ..." with a traceback and carries on.  The signal is
    recorded, so no output is committed after it; this hook keeps quiet about it and
    delivers the signal again from a helper thread, which lands once the finalizer has
    returned.  Anything else goes to ``previous``."""
    def hook(unraisable):
        sig = RECEIVED["signal"]
        if sig is not None and isinstance(unraisable.exc_type, type) and \
                issubclass(unraisable.exc_type, (Terminated, KeyboardInterrupt)):
            import _thread
            _thread.start_new_thread(_deliver_later, (sig,))   # (returns at once)
            return
        previous(unraisable)
    return hook


def _deliver_later(sig: int, after_s: float = 0.01) -> None:
    """(A helper thread) Deliver ``sig`` to the main thread's handler in ``after_s``:
    finalizers take microseconds, so it lands in ordinary code (or, should it meet
    another finalizer, comes back through the hook)."""
    import _thread
    import time
    time.sleep(after_s)
    _thread.interrupt_main(sig)


class held_back:
    """``with held_back():`` SIGINT/SIGTERM are noted, not handled, inside the block
    (main thread only; elsewhere, and for an ignored signal, nothing changes); on
    leaving, the handlers of before are back and what was noted is delivered to them.

    For a start-up that a raise half-way would leave half-built with nothing to close it
    (a Dask LocalCluster's worker processes and their semaphores), and for a commit's
    renames (:func:`stewart_plan.outputs._commit_guard`, which blocks the signals
    too).  They are not blocked here: a process started inside inherits the mask,
    through exec too."""

    _STOPS = (signal.SIGINT, signal.SIGTERM)

    def __enter__(self):
        import threading
        self.noted: list[int] = []
        self.handlers = {}
        if threading.current_thread() is threading.main_thread():
            for s in self._STOPS:
                if signal.getsignal(s) is not signal.SIG_IGN:
                    self.handlers[s] = signal.signal(s, self._note)
        return self

    def _note(self, signum, frame) -> None:
        self.noted.append(signum)

    def __exit__(self, *exc) -> None:
        for s, h in self.handlers.items():
            signal.signal(s, h)
        for s in dict.fromkeys(self.noted):
            signal.raise_signal(s)
