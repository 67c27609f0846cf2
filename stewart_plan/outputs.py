"""Writing files safely: atomic writes and staged output folders.

* atomic writes (write to a temporary name in the same folder, then rename), so
  nothing half-written is ever left behind;
* checks of output destinations before anything is computed;
* staged output folders (written in a stage, committed with a manifest), so a folder
  never holds a mix of two runs.

Re-exported by :mod:`stewart_plan.files`, where these lived before.
"""
from __future__ import annotations

import contextlib
import errno
import io
import json
import math
import os
import re
import shutil
import tempfile
from pathlib import Path
from typing import Iterable, Iterator, Mapping

import numpy as np

from .errors import input_error


# --------------------------------------------------------------------------- atomic writes

@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w", **kw) -> Iterator[io.IOBase]:
    """Open a temporary file beside ``path``; rename it over ``path`` on success.

    On any exception the temporary file is removed and ``path`` is untouched.
    """
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix="." + path.name + ".", suffix=".tmp", dir=path.parent)
    except OSError as exc:  # name the file the user asked for, not our temporary name
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    try:
        os.fchmod(fd, 0o666 & ~current_umask())  # mkstemp makes 0600; files are for sharing
        with os.fdopen(fd, mode, **kw) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if exc.filename == tmp or exc.filename is None:
            raise OSError(exc.errno, exc.strerror, str(path)) from None
        raise
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def current_umask() -> int:
    """The process umask (read without changing it for more than an instant)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text_atomic(path, text: str) -> None:
    with atomic_open(path, "w", newline="", encoding="utf-8") as fh:  # whatever the locale
        fh.write(text)


def write_json_atomic(path, obj) -> None:
    """Strict JSON (no NaN/Infinity, which other programs reject): non-finite numbers are
    written as the strings "nan", "inf", "-inf"."""
    write_text_atomic(path, json.dumps(_finite(obj), indent=2, default=json_default,
                                       allow_nan=False) + "\n")


def _finite(o):
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite(v) for v in o]
    if isinstance(o, np.ndarray):
        return _finite(o.tolist())
    if isinstance(o, (float, np.floating)) and not math.isfinite(float(o)):
        return "nan" if math.isnan(float(o)) else ("inf" if o > 0 else "-inf")
    return o


def json_default(o):
    """``json.dumps(default=...)`` for numpy arrays and scalars."""
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.bool_,)):
        return bool(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def write_csv_atomic(path, header: Iterable[str], data: np.ndarray, fmt: str = "%.9g") -> None:
    """Write a numeric table with one header row, atomically."""
    header = list(header)
    data = np.asarray(data, float)
    if data.ndim != 2 or data.shape[1] != len(header):
        raise ValueError(f"data shape {data.shape} does not match {len(header)} columns")
    buf = io.StringIO()
    buf.write(",".join(header) + "\n")
    np.savetxt(buf, data, delimiter=",", fmt=fmt)
    write_text_atomic(path, buf.getvalue())


def check_output_dir(path: str | os.PathLike, key: str | None = None) -> Path:
    """Fail early if ``path`` cannot become an output folder; leaves nothing behind.

    A missing folder is created and removed again (access bits do not tell, e.g. for
    root or under /proc)."""
    if not str(os.fspath(path)).strip():
        raise input_error("expected an output folder name, got an empty string", key=key)
    p = Path(path)
    if p.exists():
        if not p.is_dir():
            raise input_error("exists and is not a folder", p)
        if not os.access(p, os.W_OK | os.X_OK):
            raise input_error("output folder is not writable", p)
        return p
    created = []
    try:
        q = p
        missing = []
        while not q.exists() and q != q.parent:
            missing.append(q)
            q = q.parent
        for d in reversed(missing):
            try:
                d.mkdir()
            except FileExistsError:  # made meanwhile by a concurrent run: not ours
                if not d.is_dir():
                    raise
                continue
            created.append(d)
    except OSError as exc:
        raise input_error(f"cannot create output folder ({exc.strerror or exc})", p) from None
    finally:
        for d in reversed(created):
            with contextlib.suppress(OSError):
                d.rmdir()
    return p


def remove_stale(folder: str | os.PathLike, names) -> None:
    """Delete the files ``names`` in ``folder`` (left by an earlier run) if present: after a
    failed or refused run, old outputs must not look like its results."""
    p = Path(folder)
    if not p.is_dir():
        return
    for n in names:
        with contextlib.suppress(FileNotFoundError, IsADirectoryError):
            (p / n).unlink()


def check_output_file(path: str | os.PathLike, what: str = "the output",
                      key: str | None = None) -> Path:
    """Fail early if ``path`` cannot be written as a file (it is a folder, or its folder
    is missing or not writable); creates nothing."""
    if not str(os.fspath(path)).strip():
        raise input_error(f"expected a file name for {what}, got an empty string", key=key)
    p = Path(path)
    if p.is_dir():
        raise input_error(f"is a folder, expected a file name for {what}", p)
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise input_error(f"folder '{parent}' does not exist", p)
    if not os.access(parent, os.W_OK | os.X_OK):
        raise input_error(f"folder '{parent}' is not writable", p)
    return p


def ensure_output_dir(path: str | os.PathLike) -> Path:
    """Create ``path`` if needed and check it is a writable folder."""
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise input_error("exists and is not a folder", p) from None
    except OSError as exc:
        raise input_error(f"cannot create output folder ({exc.strerror})", p) from None
    if not p.is_dir():
        raise input_error("exists and is not a folder", p)
    if not os.access(p, os.W_OK | os.X_OK):
        raise input_error("output folder is not writable", p)
    return p


# --------------------------------------------------------------------------- output folders

#: the file, written last, that lists the files of the folder's last complete run
MANIFEST = "manifest.json"
_STAGE_PREFIX = ".stewart-plan-stage-"
#: errors that mean "the output cannot be written" rather than "an input is missing"
_WRITE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EIO}


class Stage:
    """The temporary folder a run writes into (``path``) and the folder it will become
    part of (``final``); see :func:`staged_output`."""

    def __init__(self, path: Path, final: Path):
        self.path = path
        self.final = final

    def final_paths(self, files: Mapping) -> dict:
        """``{key: path in the stage}`` -> ``{key: the same file in the final folder}``."""
        return {k: self.final / Path(v).name for k, v in files.items()}


def _is_write_error(exc: OSError, stage: Path) -> bool:
    if exc.errno in _WRITE_ERRNOS:
        return True
    for name in (exc.filename, getattr(exc, "filename2", None)):
        if name and str(name).startswith(str(stage)):
            return True
    return False


@contextlib.contextmanager
def staged_output(outdir: str | os.PathLike, legacy: Iterable[str] = ()) -> Iterator[Stage]:
    """Write a run into a hidden stage folder inside ``outdir``, then commit it.

    The ``with`` body writes its files into ``stage.path``.  When it ends normally the
    files are moved into ``outdir`` (renames, with SIGINT/SIGTERM held back and the
    folder locked against a concurrent commit), every file that the previous run's
    ``manifest.json`` listed and this run did not write is removed, and a new
    ``manifest.json`` is written last.  ``legacy`` holds file-name patterns this job
    writes; they are removed too, for folders written before manifests existed.

    If the body raises (bad input, a failed solve, an interrupt) or a write fails, the
    stage is removed and ``outdir`` is exactly as it was (created folders removed again).
    A failed write (disk full ...) raises :class:`~stewart_plan.errors.OutputError`
    naming ``outdir``.  Why a manifest rather than swapping in a whole folder: ``outdir``
    may hold the user's own files, or be ``.``, and a folder swap would delete them.
    """
    from .errors import OutputError
    if not str(os.fspath(outdir)).strip():
        raise input_error("expected an output folder name, got an empty string")
    final = Path(outdir)
    created = []
    q = final
    while not q.exists() and q != q.parent:
        created.append(q)
        q = q.parent
    try:  # (no create-and-remove probe here: a concurrent run may create it too)
        final.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise input_error(f"cannot create output folder ({exc.strerror or exc})", final) from None
    check_output_dir(final)
    committed = False
    stage = None
    try:
        try:
            stage = _make_stage(final)
            os.chmod(stage, 0o777 & ~current_umask())
            yield Stage(stage, final)
            _commit(stage, final, legacy)
            committed = True
        except OSError as exc:
            if stage is not None and not _is_write_error(exc, stage):
                raise
            raise OutputError(f"{final}: cannot write the output ({exc.strerror or exc}); "
                              "the previous output is kept") from None
        except OutputError as exc:
            raise OutputError(f"{final}: cannot write the output ({_reason(exc)}); the "
                              "previous output is kept") from None
    finally:
        if stage is not None:
            shutil.rmtree(stage, ignore_errors=True)
        if not committed:
            for d in created:  # innermost first; only folders this call made, if empty
                with contextlib.suppress(OSError):
                    d.rmdir()


def _make_stage(final: Path) -> Path:
    """The stage folder; if a concurrent run's probe (check_output_dir) removed ``final``
    in between, it is made again."""
    for attempt in range(3):
        try:
            return Path(tempfile.mkdtemp(prefix=_STAGE_PREFIX, dir=final))
        except FileNotFoundError:
            if attempt == 2:
                raise
            final.mkdir(parents=True, exist_ok=True)
    raise AssertionError("unreachable")  # pragma: no cover


def _reason(exc: Exception) -> str:
    m = re.search(r"\(([^()]*)\)[^()]*$", str(exc))
    return m.group(1) if m else str(exc)


def read_manifest(folder: str | os.PathLike) -> list[str] | None:
    """The file names ``folder/manifest.json`` lists, or None (absent or unreadable)."""
    try:
        data = json.loads((Path(folder) / MANIFEST).read_text(encoding="utf-8"))
        names = data["files"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if not isinstance(names, list):
        return None
    # only plain file names of this folder: a hand-edited manifest must not delete elsewhere
    return [n for n in names if isinstance(n, str) and n and n == Path(n).name
            and n not in (".", "..") and not n.startswith(".")]


@contextlib.contextmanager
def _commit_guard(folder: Path):
    """Lock ``folder`` and hold SIGINT/SIGTERM back while a commit's renames run.

    Yields ``stop()``: the signal that has stopped the run before the commit began (one
    received earlier, see :func:`stewart_plan._console.received`, or one held or pending
    now), else None.  The signals are blocked for this thread and, in the main thread,
    their Python handlers are replaced by ones that only note them: a signal delivered
    to another thread (a library's worker) runs its Python handler in the main thread,
    which must not raise half-way through the renames.  On leaving, the handlers of
    before are back, and what was held is delivered to them.  An ignored signal stays
    ignored.
    """
    import fcntl
    import signal
    import threading
    from . import _console
    stops = (signal.SIGINT, signal.SIGTERM)
    held: list[int] = []
    handlers = {}
    old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, stops)
    try:
        if threading.current_thread() is threading.main_thread():
            for s in stops:
                if signal.getsignal(s) is not signal.SIG_IGN:
                    handlers[s] = signal.signal(s, lambda signum, frame: held.append(signum))

        def stop():
            pending = [s for s in stops if s in signal.sigpending()]
            return next(iter(held + pending), None) or _console.received()

        fd = os.open(folder, os.O_RDONLY)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            yield stop
        finally:
            os.close(fd)  # releases the lock
    finally:
        for s, h in handlers.items():
            signal.signal(s, h)
        signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)  # a blocked signal arrives now
        for s in dict.fromkeys(held):                          # a noted one too
            signal.raise_signal(s)


def _commit(stage: Path, final: Path, legacy: Iterable[str]) -> None:
    new = sorted(p.name for p in stage.iterdir() if p.is_file() and p.name != MANIFEST)
    for n in new:  # contents durable before any rename
        fd = os.open(stage / n, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    manifest = json.dumps({"files": new, "written_by": "stewart_plan"}, indent=2) + "\n"
    # the new manifest is written (and made durable) in the stage first: the commit
    # itself only renames and unlinks, which a full disk cannot stop half-way
    write_text_atomic(stage / MANIFEST, manifest)
    with _commit_guard(final) as stop:
        stopped = stop()
        if stopped is None:
            _swap_in(stage, final, new, legacy)
    if stopped is not None:  # a signal ended the run before its commit: nothing changes
        import signal
        from ._console import Terminated
        raise KeyboardInterrupt if stopped == signal.SIGINT else Terminated()


def _swap_in(stage: Path, final: Path, new: list[str], legacy: Iterable[str]) -> None:
    """The commit's renames and unlinks (under :func:`_commit_guard`)."""
    import fnmatch
    old = read_manifest(final) or []
    present = [p.name for p in final.iterdir() if p.is_file()]
    stale = set(old) | {n for n in present for pat in legacy if fnmatch.fnmatch(n, pat)}
    stale -= set(new)
    stale.discard(MANIFEST)
    # the old manifest goes first: should the machine stop in the middle, the folder
    # has no manifest, which says "not a complete run"
    with contextlib.suppress(FileNotFoundError):
        (final / MANIFEST).unlink()
    for n in new:
        os.replace(stage / n, final / n)
    for n in sorted(stale):
        with contextlib.suppress(FileNotFoundError, IsADirectoryError, PermissionError):
            (final / n).unlink()
    os.replace(stage / MANIFEST, final / MANIFEST)
    fd = os.open(final, os.O_RDONLY)
    try:
        with contextlib.suppress(OSError):
            os.fsync(fd)
    finally:
        os.close(fd)
