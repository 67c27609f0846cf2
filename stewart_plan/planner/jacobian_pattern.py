"""Where the rows of a :class:`~.transcription.Transcription`'s selection depend on the
free control points: the sparsity of their Jacobian (for the banded QP and IPOPT), its
CCS order, and the banded windows of the rows and of the dead band's residuals."""
from __future__ import annotations

import casadi as ca
import numpy as np

from .row_selection import RowSelection, ccs_sparsity
from .rows import KNOT_CP, ROW_CP, ROW_WIDTH, row_windows
from .stop_rows import stop_band_rows

__all__ = ["JacobianPattern"]


class JacobianPattern:
    """The Jacobian's pattern of a transcription's row selections (a base of
    :class:`~.transcription.Transcription`, whose attributes it reads)."""

    def jac_rows(self, sel: RowSelection) -> np.ndarray:
        """Row (0 .. sel.ng - 1) of each Jacobian nonzero of the selection (triplets)."""
        return self._triplet_pattern(sel)[0]

    def jac_cols(self, sel: RowSelection) -> np.ndarray:
        """Column (0 .. nx - 1) of each Jacobian nonzero of the selection (triplets)."""
        return self._triplet_pattern(sel)[1]

    def _triplet_pattern(self, sel: RowSelection):
        """(jac_rows, jac_cols, keep) of the selection, built once it is asked for (by
        IPOPT and the numpy paths; the compiled :meth:`band_rows` does without it)."""
        got = sel._derived.get("pattern")
        if got is not None:
            return got
        kk, jk, free = sel.kk, sel.jk, self.free_cp
        # knot rows touch KNOT_CP control points, jerk rows (knots k, k+1) at most ROW_CP
        r1 = np.repeat(np.arange(kk.size), KNOT_CP * 6)
        cp1 = np.repeat(self.cps[kk], 6, axis=1).reshape(-1)
        dof1 = np.tile(np.arange(6), kk.size * KNOT_CP)
        r2 = kk.size + np.repeat(np.arange(jk.size), ROW_CP * 6)
        cp2 = np.repeat(self.j[jk][:, None] + np.arange(ROW_CP)[None, :], 6, axis=1).reshape(-1)
        dof2 = np.tile(np.arange(6), jk.size * ROW_CP)
        sr = sel.stop
        r3 = kk.size + jk.size + np.repeat(np.arange(sr.size), KNOT_CP * 6)
        cp3 = np.repeat(self.cps[self.stop.k[sr]] if sr.size else np.zeros((0, KNOT_CP), np.int64),
                        6, axis=1).reshape(-1)
        dof3 = np.tile(np.arange(6), sr.size * KNOT_CP)
        rows = np.concatenate([r1, r2, r3])
        cps = np.concatenate([cp1, cp2, cp3])
        dofs = np.concatenate([dof1, dof2, dof3])
        keep = (cps < self.ncp)
        keep[keep] &= free[cps[keep]]
        cols = self.cp_index[cps[keep]] * 6 + dofs[keep]
        return sel._derive("pattern", (rows[keep], cols, keep))     # triplet order

    def jac_sp(self, sel: RowSelection) -> ca.Sparsity:
        """CCS sparsity of the selected rows' Jacobian (built when IPOPT needs it)."""
        return self._ccs(sel)[0]

    def _ccs(self, sel: RowSelection):
        got = sel._derived.get("ccs")
        if got is None:
            got = sel._derive("ccs", ccs_sparsity(sel.ng, self.nx, self.jac_rows(sel),
                                                  self.jac_cols(sel)))
        return got

    def row_windows(self, vals: np.ndarray, sel: RowSelection
                    ) -> tuple[np.ndarray, np.ndarray]:
        """The selected rows' Jacobian nonzeros ``vals`` (in the order of jac_rows,
        jac_cols) as the banded QP wants them (:func:`~.rows.row_windows`): each row's
        first column (sel.ng,) and its values from there (sel.ng, ROW_WIDTH); the
        windows are placed once per selection."""
        c0, flat, width = self._placed_windows(sel)
        Ar = np.zeros(sel.ng * width)
        Ar[flat] = vals
        return c0, Ar.reshape(sel.ng, width)

    def _placed_windows(self, sel: RowSelection):
        """(c0, flat positions of the triplets in Ar, width) of the selection, placed once."""
        got = sel._derived.get("windows")
        if got is None:
            rows, cols = self.jac_rows(sel), self.jac_cols(sel)
            c0, _ = row_windows(sel.ng, self.nx, rows, cols, np.zeros(rows.size))
            width = min(ROW_WIDTH, self.nx)
            got = sel._derive("windows", (c0, rows * width + cols - c0[rows], width))
        return got

    def band_rows(self, x, sel: RowSelection, path: str = "c"
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The selected rows linearised at ``x`` as the banded QP wants them: values
        (sel.ng,) (scaled, as :meth:`g_values`), first columns c0 (sel.ng,) and windows
        Ar (sel.ng, ROW_WIDTH) (as :meth:`row_windows` of :meth:`jacobian_triplets`).
        ``path="c"``: one compiled pass (``_rows.c``), the numpy path when no C
        compiler works; ``"numpy"``: the numpy path."""
        cr = self.compiled_rows() if path == "c" else None
        if cr is not None and self.nx >= ROW_WIDTH:
            got = cr.band_rows(x, sel)
            if got is not None:
                if sel.stop.size:        # the stop rows in numpy: they are few
                    got = stop_band_rows(self, sel, *self.evaluate_at(x, jacobian=True)[1:],
                                         *got)
                return got
        vals = self.g_values(x, sel)
        c0, Ar = self.row_windows(self.jacobian_triplets(x, sel), sel)
        return vals, c0, Ar
