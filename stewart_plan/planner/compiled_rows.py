"""The transcription's rows through the compiled ``_rows.c``: the SQP's banded rows, the
MPC's rows of A R^-1 (called by :mod:`.mpc`) and every row's normalised value.

Each function has a numpy twin in :class:`~.transcription.Transcription` (the path when
no C compiler works); tests hold them equal.  The C reads the tables' memory, so a
:class:`CompiledRows` keeps the arrays it passes.
"""
from __future__ import annotations

import ctypes

import numpy as np

from ..cbuild import package_library
from .rows import KNOT_CP, ROW_CP, ROW_WIDTH

__all__ = ["rows_lib", "CompiledRows"]


def rows_lib() -> ctypes.CDLL | None:
    """The compiled rows (``_rows.c``), or None without a C compiler."""
    i64, ptr, dbl = ctypes.c_int64, ctypes.c_void_p, ctypes.c_double
    return package_library("_rows.c", "sp_rows", {
        "band_rows": ([i64, ptr, ptr, i64, ptr, ptr, ptr, i64, ptr, ptr] + [ptr] * 7
                      + [ptr, ptr, i64, ptr, ptr], ctypes.c_int),
        "mpc_rows": ([i64, ptr, ptr, i64, ptr, ptr, ptr, i64, ptr, ptr] + [ptr] * 9
                     + [dbl, ptr, ptr, i64, i64, ptr, i64, i64, ptr, ptr, ptr],
                     ctypes.c_int),
        "row_values": ([i64, i64, ptr, ptr, ptr, ptr, i64, ptr, ptr, ptr, dbl, ptr, ptr],
                       None)})


class CompiledRows:
    """``band_rows`` and ``row_values`` of one transcription ``tr``, with their fixed
    arguments built once (the spline weights, control points and row scales do not
    change with a selection or a rebase)."""

    def __init__(self, tr, lib: ctypes.CDLL):
        self.tr, self.lib = tr, lib
        rows = tr.rows
        sides = np.arange(rows.n_interval // 6)
        # the knot columns each kind of interval row reads (kind, knot k then k + 1, 3)
        ic = np.ascontiguousarray(tr.interval_columns(sides), np.int64)
        jc = tr._jerk_coefficients(sides)
        colof = np.where(tr.cp_index >= 0, 6 * tr.cp_index, -1).astype(np.int64)
        band = [np.ascontiguousarray(a, float) for a in (tr.w0, tr.w1, tr.w2)]
        band += [np.ascontiguousarray(tr.cps, np.int64), colof,
                 np.ascontiguousarray(tr.gsc, float), np.ascontiguousarray(jc / tr.jsc)]
        mode, a, d = tr.knot_value_scales()
        side, leg = tr.jerk_side_leg(np.arange(rows.n_interval))
        value = [np.ascontiguousarray(mode, np.int64), np.ascontiguousarray(a, float),
                 1.0 / d, side, leg, np.ascontiguousarray(jc)]
        bounds = [np.ascontiguousarray(tr.glo, float), np.ascontiguousarray(tr.ghi, float)]
        self._arrays = band + value + bounds + [ic]   # the C reads their memory
        #: the fixed arguments of ``band_rows`` and of ``mpc_rows`` (``_rows.c``)
        self.band_args = tuple(v.ctypes.data for v in band) + (ic.ctypes.data,)
        self.mpc_args = tuple(v.ctypes.data for v in band[:6] + bounds + band[6:]) + (
            float(tr.jmax / tr.jsc), ic.ctypes.data)
        #: the arguments of ``row_values`` after g (``_rows.c``)
        self.value_args = (value[0].ctypes.data, value[1].ctypes.data, value[2].ctypes.data,
                           rows.n_interval, value[3].ctypes.data, value[4].ctypes.data,
                           value[5].ctypes.data, float(1.0 / tr.jmax), ic.ctypes.data)

    def band_c0(self, sel) -> np.ndarray:
        """Each selected row's first QP column (``Transcription.row_windows``' c0) from the
        control points alone: the first free one among the row's (KNOT_CP of a knot row,
        ROW_CP of a jerk row), the window moved left where it would run past the last
        column (``sel`` a :class:`~.row_selection.RowSelection`).  Kept with the
        selection."""
        tr = self.tr
        got = sel._derived.get("band_c0")
        if got is not None:
            return got
        ncp, nx = tr.ncp, tr.nx
        free = np.flatnonzero(tr.free_cp)
        pos = np.searchsorted(free, np.arange(ncp))       # the first free point >= j
        nxt = np.where(pos < free.size, free[np.minimum(pos, max(free.size - 1, 0))]
                       if free.size else ncp, ncp)
        start = np.concatenate([tr.j[sel.kk], tr.j[sel.jk]])
        span = np.concatenate([np.full(sel.kk.size, KNOT_CP), np.full(sel.jk.size, ROW_CP)])
        f = nxt[start]
        ok = (f < start + span) & (f < ncp)
        c0 = np.where(ok, 6 * tr.cp_index[np.minimum(f, ncp - 1)], nx)
        c0 = np.ascontiguousarray(np.minimum(c0, nx - min(ROW_WIDTH, nx)), dtype=np.int64)
        return sel._derive("band_c0", c0)

    def band_rows(self, x, sel):
        """(values, c0, Ar) of the selected rows at ``x`` (see
        :meth:`Transcription.band_rows`), or None when a nonzero falls outside its
        window (the caller takes the numpy path)."""
        tr = self.tr
        c0 = self.band_c0(sel)
        _, g, J = tr.evaluate_at(x, jacobian=True)
        g, J = np.ascontiguousarray(g, float), np.ascontiguousarray(J, float)
        idx = [np.ascontiguousarray(v, np.int64)
               for v in (sel.kk, sel.cc, sel.jk, sel.jside, sel.jleg)]
        vals = np.empty(sel.ng)
        Ar = np.empty((sel.ng, ROW_WIDTH))
        err = self.lib.band_rows(sel.kk.size, idx[0].ctypes.data, idx[1].ctypes.data,
                                 sel.jk.size, idx[2].ctypes.data, idx[3].ctypes.data,
                                 idx[4].ctypes.data, tr.ngx, g.ctypes.data, J.ctypes.data,
                                 *self.band_args, c0.ctypes.data, ROW_WIDTH,
                                 vals.ctypes.data, Ar.ctypes.data)
        return None if err else (vals, c0, Ar)

    def row_values(self, g: np.ndarray, out: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`Transcription.all_row_values` of knot rows ``g`` (K, n_knot), written
        flat into ``out`` (knot rows, then jerk rows: the order of ``row_ids``) when
        given (the MPC's tick reuses one buffer)."""
        tr = self.tr
        g = np.ascontiguousarray(g, float)
        n_int = tr.rows.n_interval
        nkv = tr.K * tr.ngx
        if out is None:
            out = np.empty(nkv + max(tr.K - 1, 0) * n_int)
        self.lib.row_values(tr.K, tr.ngx, g.ctypes.data, *self.value_args, out.ctypes.data)
        return out[:nkv].reshape(tr.K, tr.ngx), out[nkv:].reshape(-1, n_int)
