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
import stat
import tempfile
from pathlib import Path
from typing import Iterable, Iterator, Mapping

import numpy as np

from .errors import OutputError, input_error


# --------------------------------------------------------------------------- atomic writes

@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w", **kw) -> Iterator[io.IOBase]:
    """Open ``path`` for writing such that nothing half-written is ever left there.

    What ``path`` names decides how (see :func:`output_target`):

    * a regular file, or nothing yet: a temporary file beside it is renamed over it on
      success (an existing file keeps its permission bits);
    * a symbolic link: followed (through any chain); the file it points to is replaced
      that way and the link stays;
    * a FIFO or a character device (``/dev/null``, a terminal): written in place, never
      replaced.  The body writes into memory and the bytes go out in one go when it ends,
      so a failure in the body sends nothing.  A FIFO nobody reads raises
      :class:`~stewart_plan.errors.OutputError` at once instead of waiting for a reader;
    * a folder, or any other kind of file: :class:`~stewart_plan.errors.StewartInputError`.

    On any exception the temporary file is removed and ``path`` is untouched.  OS errors
    name ``path``, not the temporary name (a full disk, ``/dev/full``: ``ENOSPC``).
    """
    path = Path(path)
    kind, target, st = output_target(path)
    if kind == "stream":
        with _stream_open(path, mode, **kw) as fh:
            yield fh
        return
    try:
        fd, tmp = tempfile.mkstemp(prefix="." + target.name + ".", suffix=".tmp",
                                   dir=target.parent)
    except OSError as exc:  # name the file the user asked for, not our temporary name
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    try:
        # mkstemp makes 0600; files are for sharing, and a replaced file keeps its bits
        os.fchmod(fd, (st.st_mode & 0o777) if st is not None else 0o666 & ~current_umask())
        with os.fdopen(fd, mode, **kw) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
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


def output_target(path: str | os.PathLike, what: str = "the output"
                  ) -> tuple[str, Path, os.stat_result | None]:
    """How a single-file output at ``path`` is written: ``(kind, target, stat)``.

    ``kind`` is ``"file"`` (``target`` is the file to create or replace: ``path`` with
    every symbolic link resolved; ``stat`` its status, None if it does not exist yet) or
    ``"stream"`` (a FIFO or character device, written in place through ``path``; also a
    regular file that only a kernel link such as ``/proc/self/fd/N`` still reaches, which
    is appended to).
    A folder, a block device or a socket raises
    :class:`~stewart_plan.errors.StewartInputError` (naming ``path``), as does a path
    the system cannot resolve (a loop of links, a file used as a folder, ...).
    """
    p = Path(path)
    try:
        st = os.stat(p)  # follows links, the kernel's own (/dev/stdout, /proc/self/fd/N) too
    except (FileNotFoundError, NotADirectoryError):
        st = None
    except OSError as exc:
        raise input_error(f"cannot be used as an output file ({exc.strerror or exc})", p) from None
    if st is not None:
        if stat.S_ISDIR(st.st_mode):
            raise input_error(f"is a folder, expected a file name for {what}", p)
        if stat.S_ISFIFO(st.st_mode) or stat.S_ISCHR(st.st_mode):
            return "stream", p, st
        if not stat.S_ISREG(st.st_mode):
            raise input_error("is neither a regular file, a FIFO nor a character device; "
                              f"expected a file name for {what}", p)
    target = Path(os.path.realpath(p))  # a dangling link names the file to create
    if st is not None:
        try:
            rst = os.stat(target)
        except OSError:
            rst = None
        if rst is None or (rst.st_dev, rst.st_ino) != (st.st_dev, st.st_ino):
            # a link the kernel resolves but no path reaches (a deleted file): nothing
            # to rename over, so in place
            return "stream", p, st
    return "file", target, st


@contextlib.contextmanager
def _stream_open(path: Path, mode: str, **kw) -> Iterator[io.IOBase]:
    """Collect what the body writes, then write it to the FIFO or device ``path``."""
    raw = io.BytesIO()
    fh = raw if "b" in mode else io.TextIOWrapper(raw, **kw)
    yield fh
    if fh is not raw:
        fh.flush()
    data = raw.getvalue()
    write_stream(path, data)


def write_stream(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to the existing FIFO or character device ``path``, in place (to a
    regular file: appended).

    A FIFO that nobody has open for reading, or whose reader leaves before the end,
    raises :class:`~stewart_plan.errors.OutputError` (one line naming ``path``) without
    waiting; other failures raise ``OSError`` naming ``path`` (``/dev/full``: ``ENOSPC``).
    """
    from .errors import OutputError
    # O_NONBLOCK: opening a FIFO for writing would otherwise wait for a reader forever
    # (and a serial line for its carrier); writes then block as usual
    flags = os.O_WRONLY | os.O_NOCTTY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0)
    if stat.S_ISREG(_mode(path)):  # never overwrite what is already there
        flags |= os.O_APPEND
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        if exc.errno == errno.ENXIO and stat.S_ISFIFO(_mode(path)):
            raise OutputError(f"{path}: nobody is reading this FIFO (start the reader "
                              "first); nothing written") from None
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    try:
        os.set_blocking(fd, True)
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
    except BrokenPipeError:
        raise OutputError(f"{path}: the reader closed the FIFO before the output was "
                          "complete") from None
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    finally:
        os.close(fd)


def _mode(path) -> int:
    try:
        return os.stat(path).st_mode
    except OSError:
        return 0


def current_umask() -> int:
    """The process umask (read without changing it for more than an instant)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text_atomic(path, text: str) -> None:
    with atomic_open(path, "w", newline="", encoding="utf-8") as fh:  # whatever the locale
        fh.write(text)


def write_json_atomic(path, obj) -> None:
    """Write :func:`json_text` of ``obj`` with :func:`atomic_open`."""
    write_text_atomic(path, json_text(obj))


def json_text(obj) -> str:
    """Strict JSON (no NaN/Infinity, which other programs reject), indented, with a final
    newline: non-finite numbers are written as the strings "nan", "inf", "-inf"."""
    return json.dumps(_finite(obj), indent=2, default=json_default, allow_nan=False) + "\n"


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


#: why mkdir fails when the name itself is no usable folder path (bad input, exit 2);
#: any other refusal (permissions, a read-only or special file system) means the output
#: cannot be written there (exit 1)
_BAD_PATH_ERRNOS = {errno.ENOTDIR, errno.ENAMETOOLONG, errno.ELOOP, errno.EEXIST,
                    errno.EINVAL}


def _cannot_create(p: Path, exc: OSError) -> Exception:
    """The error for a folder ``p`` that mkdir refused with ``exc``."""
    reason = exc.strerror or str(exc)
    if exc.errno in _BAD_PATH_ERRNOS:
        return input_error(f"cannot create output folder ({reason})", p)
    return OutputError(f"{p}: cannot write the output (cannot create output folder: "
                       f"{reason})")


#: the hidden folder check_output_dir makes (and removes) to see that a folder takes files
_PROBE_PREFIX = ".stewart-plan-probe-"


def _not_writable(p: Path) -> OutputError:
    return OutputError(f"{p}: cannot write the output (output folder is not writable)")


def check_output_dir(path: str | os.PathLike, key: str | None = None) -> Path:
    """Fail early if ``path`` cannot become an output folder; leaves nothing behind.

    A missing folder is created and removed again (access bits do not tell, e.g. for
    root or under /proc).  A name that is no folder (empty, a file, a path through a
    file) is a :class:`~stewart_plan.errors.StewartInputError`; a folder the system
    will not let us create or write is an :class:`~stewart_plan.errors.OutputError`
    naming it, as when a write fails later."""
    if not str(os.fspath(path)).strip():
        raise input_error("expected an output folder name, got an empty string", key=key)
    p = Path(path)
    if p.exists():
        if not p.is_dir():
            raise input_error("exists and is not a folder", p)
        if not os.access(p, os.W_OK | os.X_OK):
            raise _not_writable(p)
        try:   # what the stage will do: access bits do not tell for root, nor on a
            # read-only or special file system, and a long plan must not run in vain
            os.rmdir(tempfile.mkdtemp(prefix=_PROBE_PREFIX, dir=p))
        except OSError as exc:
            raise OutputError(f"{p}: cannot write the output ({exc.strerror or exc}); "
                              "the previous output is kept") from None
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
        raise _cannot_create(p, exc) from None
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
    """Fail early if ``path`` cannot be written as a file by :func:`atomic_open` (it is a
    folder or another kind of file that is neither a FIFO nor a character device, or
    the folder of the file it names is missing: :class:`StewartInputError`; that folder
    not writable: :class:`OutputError`, as for an output folder); creates nothing and
    opens nothing (opening a FIFO would be seen by its reader)."""
    if not str(os.fspath(path)).strip():
        raise input_error(f"expected a file name for {what}, got an empty string", key=key)
    p = Path(path)
    kind, target, _ = output_target(p, what)
    if kind == "stream":
        if not os.access(p, os.W_OK):
            raise input_error(f"is not writable ({what})", p)
        return p
    parent = target.parent
    if not parent.is_dir():
        raise input_error(f"'{parent}' is a file, not a folder" if parent.exists()
                          else f"folder '{parent}' does not exist", p)
    if not os.access(parent, os.W_OK | os.X_OK):   # a write that fails, as for a folder: exit 1
        raise OutputError(f"{p}: cannot write the output (folder '{parent}' is not writable)")
    return p


def ensure_output_dir(path: str | os.PathLike) -> Path:
    """Create ``path`` if needed and check it is a writable folder (errors as
    :func:`check_output_dir`)."""
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise input_error("exists and is not a folder", p) from None
    except OSError as exc:
        raise _cannot_create(p, exc) from None
    if not p.is_dir():
        raise input_error("exists and is not a folder", p)
    if not os.access(p, os.W_OK | os.X_OK):
        raise _not_writable(p)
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
    writes; they are removed too, for folders that hold no manifest.

    If the body raises (bad input, a failed solve, an interrupt) or a write fails, the
    stage is removed and ``outdir`` is exactly as it was (created folders removed again).
    A failed write (disk full ...) raises :class:`~stewart_plan.errors.OutputError`
    naming ``outdir``.  Why a manifest rather than swapping in a whole folder: ``outdir``
    may hold the user's own files, or be ``.``, and a folder swap would delete them.
    """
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
    except FileExistsError:
        raise input_error("exists and is not a folder", final) from None
    except OSError as exc:
        raise _cannot_create(final, exc) from None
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
    received earlier, see :func:`stewart_plan._signals.received`, or one held or pending
    now), else None.  The signals are blocked for this thread and, in the main thread,
    their Python handlers are replaced by ones that only note them: a signal delivered
    to another thread (a library's worker) runs its Python handler in the main thread,
    which must not raise half-way through the renames.  On leaving, the handlers of
    before are back, and what was held is delivered to them.  An ignored signal stays
    ignored.  The lock is waited for (another run's commit) until a signal comes; then
    ``stop()`` says so and the commit is given up.
    """
    import fcntl
    import signal
    import time
    from . import _signals
    stops = (signal.SIGINT, signal.SIGTERM)
    old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, stops)
    try:
        with _signals.held_back() as hold:   # on leaving, a noted signal is raised

            def stop():
                pending = [s for s in stops if s in signal.sigpending()]
                return next(iter(hold.noted + pending), None) or _signals.received()

            fd = os.open(folder, os.O_RDONLY)
            try:
                # another run's commit may hold the lock, for as long as that run is
                # stopped: a signal while waiting for it gives the commit up (the
                # signals are held back here, so a blocking flock would never see it)
                while True:
                    try:
                        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                        break
                    except BlockingIOError:
                        if stop() is not None:
                            break
                        time.sleep(0.005)
                yield stop
            finally:
                os.close(fd)  # releases the lock
    finally:
        # a blocked signal arrives now (a noted one, raised while blocked, too), to the
        # handlers of before
        signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)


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
        from ._signals import Terminated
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
