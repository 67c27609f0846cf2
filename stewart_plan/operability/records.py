"""One record = one task: a (cell, seed) of the sweep, planned or simulated.

:func:`run_record` is the task.  It is a module-level function of plain data (a dict
from :func:`make_task`: the problem file's text and path and the record's overrides),
so Dask pickles it by reference and any worker that can import ``stewart_plan`` runs
it.  It is deterministic: the same task gives the same record, in this process or on
any worker, except the measured times (``solve_time_s``, ``wall_time_s``, listed in
:data:`TIMING_FIELDS`).  It never raises: any exception inside is caught and returned
as a record with ``status`` and ``message``.

Record ``status``:

* ``"ok"``: planned (or simulated) and measured;
* ``"not_converged"``: the planner's solvers did not converge (the plan is their best
  limit-keeping answer; its numbers are still reported, and the record counts as
  failed);
* ``"input_error"``: the problem is impossible for this cell (e.g. ``[planner]
  initial = "reference"`` with a start out of reach), a :class:`StewartInputError`;
* ``"solver_error"``: a :class:`SolverError`;
* ``"error"``: any other exception (the message holds its type);
* ``"lost"`` (set by the driver, never by the task): the workers that ran it died
  repeatedly; ``--resume`` runs such records again.
"""
from __future__ import annotations

import hashlib
import json
import math
import time
import tomllib
from dataclasses import dataclass, fields

from .. import __version__

#: the DOFs' keys in the files (``rms_<dof>``, ``max_<dof>``, ``within_spec``): mm, deg
DOFS = ("x_mm", "y_mm", "z_mm", "rx_deg", "ry_deg", "rz_deg")
#: each DOF of :data:`DOFS` in the typed record: its name and SI unit (``rms_x_m``,
#: ``max_rx_rad``, ...) and the factor from SI to the file's unit
DOF_SI = (("x", "m", 1e3), ("y", "m", 1e3), ("z", "m", 1e3), ("rx", "rad", 180 / math.pi),
          ("ry", "rad", 180 / math.pi), ("rz", "rad", 180 / math.pi))
#: the limits whose largest used fraction a record reports (``usage_<limit>``)
USAGE_LIMITS = ("stroke", "psi", "gamma", "speed", "accel", "jerk", "push_force",
                "pull_force", "leg_power", "total_power")
#: the limits whose share the exact inversion of the record's motion demands
#: (``required_<limit>``, :mod:`stewart_plan.sizing`): the sizing figures per sea state
REQUIRED_LIMITS = ("stroke", "psi", "gamma", "speed", "accel", "jerk", "push_force",
                   "pull_force", "leg_power", "total_power")
#: fields that are measurements of time, not results (they differ run to run)
TIMING_FIELDS = ("solve_time_s", "wall_time_s")
#: record statuses that do not count as a result
FAILED = ("not_converged", "input_error", "solver_error", "error", "lost")

#: per process: one Kinematics per platform (building one loads the compiled kernels)
_KIN_CACHE: dict = {}


@dataclass(frozen=True)
class SweepRecord:
    """One record of a sweep, typed, SI: the fields of its JSON form (:func:`run_record`,
    ``OUT/records/<name>.json``) and of its ``operability.csv`` row.

    The task: ``name``, ``task_hash``, ``mode``, ``hs_m`` (m), ``tp_s`` (s),
    ``heading_rad`` (rad), ``seed``, ``duration_s`` (s) and ``amplitudes`` (with the
    others the record's ``[base]`` overrides, :func:`base_overrides`).  The result:
    ``status`` and ``message``; ``within_spec`` the share of time within ``[spec]`` in
    every DOF (0..1) and ``within_spec_by_dof`` (DOF, share) per DOF ``x`` ... ``rz``
    (empty when not measured); ``feasible`` (None when not measured) and ``violations``;
    ``solver_status``; ``rms_<dof>_<unit>``/``max_<dof>_<unit>`` RMS and max |upper pose -
    reference| (``rms_x_m`` ... in m, ``rms_rx_rad`` ... in rad, :data:`DOF_SI`);
    ``usage_<limit>`` (:func:`usage`) and ``required_<limit>`` (:func:`required`), shares
    of a limit (1 at the limit), and ``binds_first``; ``solve_time_s`` and ``wall_time_s``
    (s).  NaN: not measured.

    The JSON form (and ``operability.csv``) has the files' units (:data:`FILE_UNITS`):
    ``heading_deg`` in deg, ``within_spec_pct`` and ``within_spec`` in %, ``rms_x_mm``
    ... ``rms_rz_deg`` in mm and deg; :meth:`from_dict` and :meth:`to_dict` convert.
    """

    name: str
    task_hash: str
    mode: str
    hs_m: float
    tp_s: float
    heading_rad: float
    seed: int
    duration_s: float
    amplitudes: str
    status: str
    message: str
    within_spec: float
    within_spec_by_dof: tuple[tuple[str, float], ...]
    feasible: bool | None
    violations: int
    solver_status: str | None
    rms_x_m: float
    max_x_m: float
    rms_y_m: float
    max_y_m: float
    rms_z_m: float
    max_z_m: float
    rms_rx_rad: float
    max_rx_rad: float
    rms_ry_rad: float
    max_ry_rad: float
    rms_rz_rad: float
    max_rz_rad: float
    usage_stroke: float
    usage_psi: float
    usage_gamma: float
    usage_speed: float
    usage_accel: float
    usage_jerk: float
    usage_push_force: float
    usage_pull_force: float
    usage_leg_power: float
    usage_total_power: float
    required_stroke: float
    required_psi: float
    required_gamma: float
    required_speed: float
    required_accel: float
    required_jerk: float
    required_push_force: float
    required_pull_force: float
    required_leg_power: float
    required_total_power: float
    binds_first: str | None
    solve_time_s: float
    wall_time_s: float

    @property
    def failed(self) -> bool:
        """The record does not count as a result (:data:`FAILED`)."""
        return self.status in FAILED

    @classmethod
    def from_dict(cls, rec: dict) -> SweepRecord:
        """The record of its JSON form (a stored record's "nan", "inf" strings are the
        numbers), in SI."""
        kw = {}
        for f in fields(cls):
            if f.name in ("amplitudes", "within_spec_by_dof"):
                continue
            key, factor = FILE_UNITS.get(f.name, (f.name, 1.0))
            v = rec[key]
            kw[f.name] = _number(v) / factor if f.type == "float" else v
        by_dof = {k: _number(v) / 100.0 for k, v in rec["within_spec"].items()}
        return cls(**kw, amplitudes=rec["base"]["amplitudes"],
                   within_spec_by_dof=tuple((d, by_dof[k]) for (d, _, _), k in zip(DOF_SI, DOFS)
                                            if k in by_dof))

    def to_dict(self) -> dict:
        """The JSON form (:func:`run_record`'s dict, its keys in their order), in the
        files' units.  The stored form is the exact one (the sweep's files are written
        from it); a converted number of this may differ from it in its last bit."""
        out = {}
        for f in fields(self):
            if f.name in ("amplitudes", "within_spec_by_dof"):
                continue
            if f.name == "status":
                out["base"] = {"hs_m": self.hs_m, "tp_s": self.tp_s,
                               "heading_deg": out["heading_deg"], "seed": self.seed,
                               "duration_s": self.duration_s, "amplitudes": self.amplitudes}
            key, factor = FILE_UNITS.get(f.name, (f.name, None))
            v = getattr(self, f.name)
            out[key] = v if factor is None else v * factor
            if f.name == "within_spec":
                keys = dict(zip((d for d, _, _ in DOF_SI), DOFS))
                out["within_spec"] = {keys[d]: v * 100.0 for d, v in self.within_spec_by_dof}
        return out


#: the fields of :class:`SweepRecord` whose JSON form has another unit: field -> (key in
#: the JSON form and operability.csv, factor from SI to the file's unit)
FILE_UNITS = {"heading_rad": ("heading_deg", 180 / math.pi),
              "within_spec": ("within_spec_pct", 100.0),
              **{f"{s}_{d}_{u}": (f"{s}_{key}", factor)
                 for (d, u, factor), key in zip(DOF_SI, DOFS) for s in ("rms", "max")}}


def _number(v) -> float:
    """A stored number: the strict-JSON strings "nan", "inf", "-inf" are the floats."""
    return float(v)


def cell_name(hs_m: float, tp_s: float, heading_deg: float) -> str:
    """``hs1.5_tp8_hd180``: a cell's name in file names."""
    return f"hs{hs_m:g}_tp{tp_s:g}_hd{heading_deg:g}"


def record_name(task: dict) -> str:
    """``<cell>_<seed>``, the record's file name without ``.json``."""
    return f"{cell_name(task['hs_m'], task['tp_s'], task['heading_deg'])}_{task['seed']}"


def make_task(sweep, hs_m: float, tp_s: float, heading_deg: float, seed: int) -> dict:
    """The plain data of one record (picklable; JSON-ready).  ``task_hash`` is a digest
    of what the result depends on: the problem file's text (not its path, so a moved
    folder resumes; files it names, such as a ``rao_file``, are not hashed), the
    overrides, the mode and the package version.  A stored record is reused by
    ``--resume`` only when its hash matches."""
    task = {"problem_text": sweep.problem_text, "problem_path": sweep.problem_path,
            "mode": sweep.mode, "hs_m": float(hs_m), "tp_s": float(tp_s),
            "heading_deg": float(heading_deg), "seed": int(seed),
            "duration_s": float(sweep.duration_s), "amplitudes": sweep.amplitudes}
    blob = json.dumps({**{k: v for k, v in task.items() if k != "problem_path"},
                       "version": __version__}, sort_keys=True).encode()
    task["task_hash"] = hashlib.sha256(blob).hexdigest()[:16]
    task["name"] = record_name(task)
    return task


def base_overrides(task: dict) -> dict:
    """The ``[base]`` keys a record sets: the problem with them is the record (``stewart-plan
    run`` of that problem plans it again)."""
    out = {k: task[k] for k in ("hs_m", "tp_s", "heading_deg", "seed", "duration_s")}
    out["amplitudes"] = task.get("amplitudes", "deterministic")
    return out


def problem_of(task: dict):
    """The :class:`~stewart_plan.problem.Problem` of a task (its [base] overridden)."""
    from ..problem import parse_problem
    data = tomllib.loads(task["problem_text"])
    base = dict(data.get("base", {}))
    base.update(base_overrides(task))
    data["base"] = base
    return parse_problem(data, task["problem_path"])


def _kinematics(platform):
    from ..kinematics import Kinematics
    key = platform.fingerprint()
    kin = _KIN_CACHE.get(key)
    if kin is None:
        kin = Kinematics(platform)
        # one task per core: the kernels' OpenMP threads would compete with the other
        # workers (the batch loop is per sample, so the thread count never changes a result)
        for k in (kin.kernels or {}).values():
            k.threads = 1
        _KIN_CACHE[key] = kin
    return kin


def usage(margins: dict) -> dict:
    """``usage_<limit>``: the largest fraction of each limit used, from a report's
    ``margins`` (``{limit: {"margin", "bound", "status"}}``, report units).

    psi, gamma, speed, accel, jerk, push_force, pull_force, leg_power, total_power:
    ``1 - margin / bound`` (margin = bound - the peak).
    stroke: the largest excursion from mid-stroke over half the stroke,
    ``1 - min(margin_min, margin_max) / (S / 2)`` (1 = at an end).  A limit that was not
    checked gives NaN.  Above 1 means broken."""
    out = {}
    for k in USAGE_LIMITS:
        if k == "stroke":
            lo, hi = margins.get("stroke_min", {}), margins.get("stroke_max", {})
            if lo.get("margin") is None or hi.get("margin") is None or not hi.get("bound"):
                out["usage_stroke"] = math.nan
            else:
                out["usage_stroke"] = 1.0 - min(lo["margin"], hi["margin"]) / (hi["bound"] / 2)
            continue
        m = margins.get(k, {})
        out[f"usage_{k}"] = (1.0 - m["margin"] / m["bound"]) if (
            m.get("margin") is not None and m.get("bound")) else math.nan
    return out


def _blank(task: dict) -> dict:
    rec = {"name": task["name"], "task_hash": task["task_hash"], "mode": task["mode"],
           "hs_m": task["hs_m"], "tp_s": task["tp_s"], "heading_deg": task["heading_deg"],
           "seed": task["seed"], "duration_s": task["duration_s"],
           "base": base_overrides(task), "status": "error",
           "message": "", "within_spec_pct": math.nan, "within_spec": {}, "feasible": None,
           "violations": 0, "solver_status": None}
    for d in DOFS:
        rec[f"rms_{d}"] = math.nan
        rec[f"max_{d}"] = math.nan
    for k in USAGE_LIMITS:
        rec[f"usage_{k}"] = math.nan
    for k in REQUIRED_LIMITS:
        rec[f"required_{k}"] = math.nan
    rec["binds_first"] = None
    rec["solve_time_s"] = math.nan
    rec["wall_time_s"] = math.nan
    return rec


def _fill(rec: dict, report: dict) -> None:
    ws = report["within_spec_pct"]
    rec["within_spec_pct"] = float(ws["overall"])
    rec["within_spec"] = {k: float(v) for k, v in ws.items() if k not in ("overall", "within")}
    rec["feasible"] = bool(report["feasible"])
    rec["violations"] = len(report.get("violations") or [])
    for d in DOFS:
        r = report["residual"][d]
        rec[f"rms_{d}"] = float(r["rms"])
        rec[f"max_{d}"] = float(r["max"])
    rec.update(usage(report["margins"]))


def required(problem, kin) -> dict:
    """``required_<limit>``: the share of each limit (:data:`REQUIRED_LIMITS`) the exact
    inversion of the record's reference over its base demands (:mod:`stewart_plan.sizing`;
    the stroke's is its excursion from mid-stroke; NaN where the platform sets no limit),
    and ``binds_first``: the limit of the largest share (None without one)."""
    from ..dynamics import Dynamics
    from ..sizing import demands, size_entries
    base = problem.base_trajectory()
    ref = problem.reference(base)
    dyn = Dynamics(problem.platform, problem.payload, problem.gravity)
    d = demands(kin, dyn, ref.t, ref.pose, base.pose, ref.rate, base.rate, ref.acc, base.acc)
    e = size_entries(problem.platform, d, None)
    out, best = {}, (-math.inf, None)
    for k in REQUIRED_LIMITS:
        names = ("stroke_max", "stroke_min") if k == "stroke" else (k,)
        us = [e[n].usage for n in names if n in e and e[n].usage is not None]
        u = max(us) if us else math.nan
        out[f"required_{k}"] = float(u)
        if us and u > best[0]:
            best = (u, k)
    out["binds_first"] = best[1]
    return out


def run_record(task: dict) -> dict:
    """Plan (``mode = "plan"``) or simulate (``"simulate"``) one record; never raises.

    Returns the record (a JSON-ready dict): the task's ``hs_m, tp_s, heading_deg, seed,
    duration_s, mode, name, task_hash``; ``status`` and ``message``;
    ``within_spec_pct`` (share of time within ``[spec]`` in every DOF, 0..100) and
    ``within_spec`` per DOF; ``feasible`` (every limit kept) and the number of
    ``violations``; ``rms_<dof>`` and ``max_<dof>`` of upper pose - reference (mm, deg; at the
    problem's tool point, if any);
    ``usage_<limit>`` (:func:`usage`); ``required_<limit>`` and ``binds_first``
    (:func:`required`); ``solver_status``; ``solve_time_s`` (planner
    solve time; simulate: the closed loop's wall time) and ``wall_time_s`` (the whole
    task).
    """
    from threadpoolctl import threadpool_limits
    # BLAS on one thread, wherever the record runs: a multi-threaded BLAS splits long
    # dot products differently, and the plans differed in their last digits between this
    # process (all cores) and a Dask worker (one thread by Dask's default environment)
    with threadpool_limits(limits=1, user_api="blas"):
        return _run_record(task)


def _run_record(task: dict) -> dict:
    from ..errors import SolverError, StewartInputError
    t0 = time.perf_counter()
    rec = _blank(task)
    try:
        problem = problem_of(task)
        kin = _kinematics(problem.platform)
        rec.update(required(problem, kin))
        if task["mode"] == "simulate":
            from ..control.simulate import simulate
            res = simulate(problem, kin, references=False, threaded=False)   # the same run inline
            _fill(rec, res.report())
            rec["solver_status"] = "closed_loop"
            rec["solve_time_s"] = float(res.wall_time_s)
            rec["status"] = "ok"
        else:
            from ..pipeline import plan_problem
            pr = plan_problem(problem, kin, with_baseline=False)
            _fill(rec, pr.report())
            s = pr.plan.solver
            rec["solver_status"] = s.text
            rec["solve_time_s"] = float(s.solve_time_s)
            if pr.converged:
                rec["status"] = "ok"
            else:
                rec["status"] = "not_converged"
                rec["message"] = f"the planner did not converge (solver status " \
                                 f"{s.text!r}); its best limit-keeping answer is reported"
    except StewartInputError as exc:
        rec.update(status="input_error", message=str(exc))
    except SolverError as exc:
        rec.update(status="solver_error", message=f"{exc.status}: {exc}")
    except Exception as exc:  # noqa: BLE001  -- a record never stops the sweep
        rec.update(status="error", message=f"{type(exc).__name__}: {exc}")
    rec["wall_time_s"] = time.perf_counter() - t0
    return rec


def comparable(rec: dict) -> dict:
    """A record without its measured times: what serial and cluster runs must share."""
    return {k: v for k, v in rec.items() if k not in TIMING_FIELDS}
