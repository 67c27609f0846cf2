"""A banded interior-point QP solver (C, compiled once), for the planner's SQP.

``min 1/2 x'Hx + q'x  s.t.  l <= A x <= u`` where H has a small half-bandwidth ``b``
and each row of A touches ``W`` consecutive columns: the shape every Newton system
of the knot-wise motion-compensation problem has.  One interior-point iteration is a
banded Cholesky, O(n b^2), so a 2,000-knot QP takes tens of milliseconds.
"""
from __future__ import annotations

import ctypes

import numpy as np

from .cbuild import package_library
from .status import SolverStatus

# portable: no -march=native in a shared cache (the CPU's AVX2 comes from
# cbuild.host_vector_flags, part of the cache key); -pthread for the per-thread
# workspace's key (in libc itself from glibc 2.34 on, in libpthread before)
_FLAGS = ["-funroll-loops", "-pthread"]


def _load():
    """The compiled solver (``_bandqp.c``), or None without a C compiler."""
    P = ctypes.POINTER            # every integer of the C side is int64_t
    i64, dbl, pd = ctypes.c_int64, ctypes.c_double, ctypes.POINTER(ctypes.c_double)
    return package_library("_bandqp.c", "sp_bandqp", {
        "bandqp_solve": ([i64, i64, pd, pd, i64, i64, P(i64), pd, pd, pd, pd, pd, pd, dbl,
                          i64, P(i64), i64, dbl, pd, pd], ctypes.c_int),
        "bandqp_release": ([], None)},
        extra_flags=_FLAGS)


def available() -> bool:
    return _load() is not None


#: the C solver's return codes
STATUS = {0: SolverStatus.SUCCESS, 1: SolverStatus.ITERATION_LIMIT,
          2: SolverStatus.FACTORIZATION_FAILED, 3: SolverStatus.NON_FINITE}


def release_workspace() -> None:
    """Free the calling thread's solver workspace.  The C solver keeps its arrays (about
    600 bytes a row) between solves, in each thread, so that an SQP's QPs of similar
    size reuse them; a plan frees them when it ends.  A no-op without a compiler."""
    lib = _load()
    if lib is not None:
        lib.bandqp_release()


def band_matvec(Hb: np.ndarray, v: np.ndarray) -> np.ndarray:
    """H v (n,) for the symmetric H given by its lower band ``Hb`` (b + 1, n),
    ``Hb[d, i] = H[i + d, i]`` (the layout of :func:`solve`)."""
    Hv = Hb[0] * v
    for d in range(1, Hb.shape[0]):
        Hv[d:] += Hb[d, :-d] * v[:-d]
        Hv[:-d] += Hb[d, :-d] * v[d:]
    return Hv


def solve(Hb: np.ndarray, q: np.ndarray, c0: np.ndarray, Ar: np.ndarray, lo: np.ndarray,
          hi: np.ndarray, x0: np.ndarray, tol: float = 1e-9, max_iter: int = 100,
          z0: tuple[np.ndarray, np.ndarray] | None = None, elastic: float = 0.0,
          info: dict | None = None, reg: np.ndarray | None = None):
    """Solve the banded QP; returns (x, z_lower, z_upper, status, iterations).

    ``status`` is a :class:`~stewart_plan.status.SolverStatus` (a ``str``: it compares
    equal to the status strings ``"Solve_Succeeded"`` and so on).

    ``elastic`` > 0 makes every row elastic with that l1 penalty per unit of violation
    (the QP is then always feasible; see ``_bandqp.c``); ``info``, when given, receives
    ``violation``: the largest amount by which a row gives way at the solution.
    ``reg`` (m,) >= 0, when given, makes the rows with ``reg > 0`` quadratically elastic:
    a row may give way by t at the cost t^2 / (2 reg), so ``lo <= A x <= hi`` is a dead
    band of the cost (the planner's tolerance spec).  Their multipliers are then the
    gradient of that cost, not of a limit.

    ``Hb`` (b + 1, n) lower band of H (``Hb[d, i] = H[i + d, i]``); ``c0`` (m,) first
    column of each row of A, ``Ar`` (m, W) its values; ``lo``/``hi`` (m,) bounds (use
    +-inf for none); ``x0`` (n,) start; ``z0`` = (z_lower, z_upper) (m,) multipliers of
    a similar QP for a warm start.
    """
    lib = _load()
    if lib is None:
        raise RuntimeError("no C compiler: the banded QP solver is unavailable")
    b = Hb.shape[0] - 1
    n = Hb.shape[1]
    m, W = Ar.shape
    if W - 1 > b:
        raise ValueError(f"rows {W} wide need a half-bandwidth >= {W - 1}, got {b}")
    HbT = np.ascontiguousarray(Hb.T)             # column j: its band entries
    x = np.array(x0, dtype=float, copy=True)
    zl = np.zeros(m) if z0 is None else np.array(z0[0], dtype=float, copy=True)
    zu = np.zeros(m) if z0 is None else np.array(z0[1], dtype=float, copy=True)
    it = ctypes.c_int64(0)
    viol = ctypes.c_double(0.0)
    dp = lambda a: a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
    c0 = np.ascontiguousarray(c0, dtype=np.int64)
    if m and (c0.min() < 0 or c0.max() + W > n):   # the C side reads W columns from c0
        raise ValueError(f"row windows must lie in the {n} columns: c0 in "
                         f"[{c0.min()}, {c0.max()}] with width {W}")
    Ar = np.ascontiguousarray(Ar, dtype=float)
    lo = np.ascontiguousarray(np.where(np.isfinite(lo), lo, -1e20), dtype=float)
    hi = np.ascontiguousarray(np.where(np.isfinite(hi), hi, 1e20), dtype=float)
    q = np.ascontiguousarray(q, dtype=float)
    if reg is not None:
        reg = np.ascontiguousarray(reg, dtype=float)
        if reg.shape != (m,) or not np.all(reg >= 0):
            raise ValueError(f"reg must be {m} values >= 0")
    st = lib.bandqp_solve(n, b, dp(HbT), dp(q), m, W,
                          c0.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)), dp(Ar), dp(lo),
                          dp(hi), dp(x), dp(zl), dp(zu), tol, max_iter, ctypes.byref(it),
                          int(z0 is not None), float(elastic), ctypes.byref(viol),
                          None if reg is None else dp(reg))
    status = STATUS.get(st, SolverStatus.OTHER)
    if status is SolverStatus.SUCCESS and not np.all(np.isfinite(x)):
        status = SolverStatus.NON_FINITE   # never hand a non-finite step on as a solution
    if info is not None:
        info["violation"] = float(viol.value)
    return x, zl, zu, status, int(it.value)
