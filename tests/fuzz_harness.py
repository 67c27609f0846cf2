"""The fuzz suite's harness: run one command in-process under a time limit and check the
robustness invariants.

Invariants of every case:

* the exit code is 0, 1 or 2 (130/143 for signals, in the subprocess tests);
* nothing escapes ``main`` (no traceback), and on exit 2 stderr is exactly one line;
* no case takes longer than :data:`CASE_TIMEOUT_S` (an alarm turns a hang into a failure);
* on exit 2 of a command reading one CSV, the message names the file, and for a bad
  cell or sample also the line and the column;
* every output folder is either exactly as before the case or holds one complete new
  run: its ``manifest.json`` lists files that all exist, the previous run's files that
  the new run did not write are gone, and no stage folder or ``.tmp`` file is left;
* a printed check whose table leaves a limit of the platform unchecked never ends in
  the unqualified "FEASIBLE: every checked limit holds" verdict.

:func:`run_case` keeps the case's inputs when an invariant fails (the assertion says
where), so that the input can be added to the catalogue in ``tests/data/fuzz/``.
"""
from __future__ import annotations

import collections
import contextlib
import io
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

from stewart_plan.cli import main

#: wall-clock bound of one case, s
CASE_TIMEOUT_S = 60.0
#: cases run per category in this pytest run (printed in the pytest summary)
COUNTS: collections.Counter = collections.Counter()
#: exit codes per category
CODES: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
FOUND_DIR = Path(tempfile.gettempdir()) / "stewart_plan_fuzz_found"


class Hang(BaseException):
    """A case ran longer than its time limit (a BaseException: no `except Exception` in
    the code under test may swallow it)."""


@contextlib.contextmanager
def time_limit(seconds: float, error: type[BaseException] = Hang):
    """Raise ``error`` in the main thread once ``seconds`` have passed (SIGALRM)."""
    def on_alarm(signum, frame):
        raise error(f"ran longer than {seconds:g} s")
    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def snapshot(folder: Path) -> dict | None:
    """{name: bytes} of the files of ``folder`` (None when it does not exist)."""
    if not folder.exists():
        return None
    return {p.name: (p.read_bytes() if p.is_file() else None) for p in sorted(folder.iterdir())}


def previous_run(folder: Path) -> dict:
    """Fill ``folder`` with a complete fake previous run (manifest included)."""
    folder.mkdir(parents=True, exist_ok=True)
    files = {"plan.csv": b"old plan\n", "report.json": b"{}\n", "setpoints.h": b"/* old */\n",
             "base.png": b"old png"}
    for n, b in files.items():
        (folder / n).write_bytes(b)
    (folder / "manifest.json").write_text(json.dumps({"files": sorted(files)}))
    (folder / "user_notes.txt").write_text("the user's own file")
    return snapshot(folder)


def check_folder(folder: Path, before: dict | None, rc: int) -> None:
    after = snapshot(folder)
    if after == before:
        return
    assert after is not None, f"{folder}: the previous output folder disappeared"
    stray = [n for n in after if n.startswith(".stewart-plan-stage-") or n.endswith(".tmp")]
    assert not stray, f"{folder}: left behind {stray}"
    assert rc in (0, 1), f"{folder}: exit {rc} but the folder changed"
    assert "manifest.json" in after, f"{folder}: changed, but holds no manifest.json"
    listed = json.loads(after["manifest.json"])["files"]
    missing = [n for n in listed if n not in after]
    assert not missing, f"{folder}: the manifest lists missing files {missing}"
    if before:
        old = json.loads(before["manifest.json"])["files"] if "manifest.json" in before else []
        stale = [n for n in old if n not in listed and n in after]
        assert not stale, f"{folder}: stale files of the previous run survived: {stale}"
        if "user_notes.txt" in before:
            assert after.get("user_notes.txt") == before["user_notes.txt"], \
                f"{folder}: the user's own file was touched"


UNQUALIFIED = "FEASIBLE: every checked limit holds at every sample."
#: the reason of a "not checked" row for a limit the platform does not have
NOT_A_LIMIT = "no spherical-joint limit"


def check_verdicts(stdout: str) -> None:
    """Each printed check table (from its "check of" line on) that marks a limit of the
    platform "not checked" must say so in its verdict."""
    blocks = stdout.split("\ncheck of ")
    for block in blocks:
        unchecked = [ln.split()[0] for ln in block.splitlines()
                     if "  not checked (" in ln and NOT_A_LIMIT not in ln]
        if unchecked:
            assert UNQUALIFIED not in block, \
                f"unqualified FEASIBLE though {unchecked} were not checked"


#: messages about one cell or sample of a CSV: they must name its line and column
_CELL_MESSAGES = re.compile(r"is not a number|is not a finite number|is out of range|"
                            r"must be uniformly spaced|does not increase|motion jumps")


def check_csv_message(text: str, csv_path: str) -> None:
    """An exit-2 message of a command whose one input is the CSV ``csv_path`` names that
    file; one about a cell or a sample also names its line and its column."""
    assert csv_path in text, f"the message does not name {csv_path}"
    if _CELL_MESSAGES.search(text):
        assert re.search(re.escape(csv_path) + r":\d+: column '[^']+'", text), \
            "a cell's or sample's message without the file's line and the column's name"


def run_case(category: str, argv: list[str], outdirs: list[Path] = (), inputs: dict | None = None,
             timeout: float = CASE_TIMEOUT_S, allowed=(0, 1, 2), want_stdout: bool = False,
             csv_path: str | None = None):
    """Run ``stewart-plan ARGV`` in-process and check the invariants; returns (rc, stderr),
    or (rc, stderr, stdout) with ``want_stdout``.

    ``inputs`` ({name: text or bytes}) are saved under FOUND_DIR when a check fails.
    ``csv_path``: the command's one input file, which every exit-2 message must name
    (:func:`check_csv_message`)."""
    COUNTS[category] += 1
    befores = [snapshot(Path(d)) for d in outdirs]
    err = io.StringIO()
    out = io.StringIO()
    rc = None
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out), \
                warnings.catch_warnings():
            warnings.simplefilter("ignore")    # warnings are not the one-line message
            with time_limit(timeout):
                rc = main(argv)
        text = err.getvalue()
        assert rc in allowed, f"exit code {rc!r}"
        assert "Traceback" not in text, "traceback in stderr"
        assert "internal error" not in text, "an internal error (a bug caught by main)"
        if rc == 2:
            lines = [ln for ln in text.splitlines() if ln.strip()]
            assert len(lines) == 1, f"exit 2 with {len(lines)} lines of stderr"
            if csv_path is not None:
                check_csv_message(text, csv_path)
        for d, b in zip(outdirs, befores):
            check_folder(Path(d), b, rc)
        check_verdicts("\n" + out.getvalue())
    except BaseException as exc:
        where = _keep(category, argv, inputs)
        raise AssertionError(f"fuzz case failed ({category}: {type(exc).__name__}: {exc}); "
                             f"argv {argv}; stderr {err.getvalue()[-800:]!r}; inputs kept in "
                             f"{where}") from exc
    CODES[category][rc] += 1
    if os.environ.get("FUZZ_VERBOSE"):  # see what the cases get to
        print(f"[{category}] {rc} {err.getvalue().strip()[:300]}", file=sys.__stderr__)
    if want_stdout:
        return rc, err.getvalue(), out.getvalue()
    return rc, err.getvalue()


def _keep(category: str, argv, inputs) -> Path:
    FOUND_DIR.mkdir(parents=True, exist_ok=True)
    d = Path(tempfile.mkdtemp(prefix=category + "-", dir=FOUND_DIR))
    (d / "argv.json").write_text(json.dumps([str(a) for a in argv]))
    for name, data in (inputs or {}).items():
        p = d / name
        if isinstance(data, bytes):
            p.write_bytes(data)
        else:
            p.write_text(str(data), encoding="utf-8")
    return d


@contextlib.contextmanager
def case_dir():
    """A fresh temporary folder per case (hypothesis examples cannot use tmp_path)."""
    d = Path(tempfile.mkdtemp(prefix="sp_fuzz_"))
    try:
        yield d
    finally:
        shutil.rmtree(d, ignore_errors=True)


# --------------------------------------------------------------------------- TOML writing

def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):  # a TOML basic string: no surrogate escapes, DEL escaped
        return json.dumps(v, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def toml_dumps(doc: dict) -> str:
    """A small TOML writer for nested dicts; lists of dicts become arrays of tables."""
    lines: list[str] = []

    def table(prefix: str, d: dict):
        simple = {k: v for k, v in d.items()
                  if not isinstance(v, dict) and not (isinstance(v, list) and v
                                                      and all(isinstance(x, dict) for x in v))}
        if prefix:
            lines.append(f"[{prefix}]")
        for k, v in simple.items():
            lines.append(f"{json.dumps(k)} = {toml_value(v)}")
        for k, v in d.items():
            name = f"{prefix}.{json.dumps(k)}" if prefix else json.dumps(k)
            if isinstance(v, dict):
                table(name, v)
            elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
                for x in v:
                    lines.append(f"[[{name}]]")
                    for kk, vv in x.items():
                        lines.append(f"{json.dumps(kk)} = {toml_value(vv)}")
    table("", doc)
    return "\n".join(lines) + "\n"


def summary() -> str:
    rows = [f"  {c:<18} {n:>5} cases   exit codes {dict(sorted(CODES[c].items()))}"
            for c, n in sorted(COUNTS.items())]
    return "\n".join(["fuzz cases run:"] + rows + [f"  {'total':<18} {sum(COUNTS.values()):>5}"])


def env_without_cache_clutter(cache: Path) -> dict:
    return dict(os.environ, STEWART_PLAN_CACHE=str(cache))


def disposition(pid: int, sig: int = signal.SIGTERM) -> str | None:
    """"caught", "ignored" or "default" for ``sig`` in process ``pid``, from
    ``/proc/PID/status`` (None: the process is gone, or no /proc)."""
    try:
        f = dict(ln.split(":", 1) for ln in Path(f"/proc/{pid}/status").read_text().splitlines()
                 if ":" in ln)
    except OSError:
        return None
    bit = 1 << (sig - 1)
    return "caught" if int(f["SigCgt"], 16) & bit else \
        "ignored" if int(f["SigIgn"], 16) & bit else "default"


def signal_run(argv: list[str], cwd: Path, delay: float, sig: int):
    """Start ``python -m stewart_plan ARGV`` in ``cwd``, send ``sig`` after ``delay`` s and
    wait (at most CASE_TIMEOUT_S): (the signal's disposition when sent, the exit code,
    stderr, the time it was sent).  The exit code is counted in CODES["signal"]."""
    proc = subprocess.Popen([sys.executable, "-m", "stewart_plan", *argv],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            cwd=cwd)
    time.sleep(delay)
    state = disposition(proc.pid, sig)
    proc.send_signal(sig)
    t_sent = time.time()
    try:
        _, err = proc.communicate(timeout=CASE_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise AssertionError(f"no exit {CASE_TIMEOUT_S} s after {signal.Signals(sig).name}")
    CODES["signal"][proc.returncode] += 1
    return state, proc.returncode, err, t_sent
