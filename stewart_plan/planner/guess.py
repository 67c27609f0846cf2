"""The initial guess of a window's solvers: the given points (a receding window's
overlap), exact inversion where it breaks the limits only mildly, and elsewhere riding
the base at home, faded in around the knots where exact inversion breaks a limit."""
from __future__ import annotations

import numpy as np

from .initial import ride_states
from .reference import Reference
from .spline import initial_control_points
from .transcription import Transcription

__all__ = ["initial_guess", "fade_join"]


def _quasi_interpolant(f: np.ndarray, m: int, ncp: int) -> np.ndarray:
    """Control points (ncp, 6) of a cubic B-spline (one interval per m knots) close to the
    knot values f (K, 6): c_i = (8 f(s_i) - f(s_i - h) - f(s_i + h)) / 6 at the interval
    starts s_i = (i - 1) m (the standard quasi-interpolant, exact for cubics); beyond the
    ends f is continued by point reflection (keeps its value and slope there)."""
    K = f.shape[0]

    def at(j):
        lo, hi = j < 0, j > K - 1
        jj = np.clip(j, 0, K - 1)
        out = f[jj].copy()
        out[lo] = 2 * f[0] - f[np.clip(-j[lo], 0, K - 1)]
        out[hi] = 2 * f[K - 1] - f[np.clip(2 * (K - 1) - j[hi], 0, K - 1)]
        return out

    s = (np.arange(ncp) - 1) * m
    return (8 * at(s) - at(s - m) - at(s + m)) / 6


def _ride_guess(kin, ref: Reference, base, core: np.ndarray, free_cp: np.ndarray, d_fixed,
                m: int, ramp_s: float, join_s: float) -> np.ndarray:
    """Initial control points (ncp, 6): ride the base at home where exact inversion
    breaks a limit (``core`` knots), blended smoothly into exact inversion over
    ``ramp_s`` s around it.  Riding keeps every limit, so the SQP starts near a
    limit-keeping point and its first QPs are feasible; zero deviation (exact inversion)
    would start it where the limits are broken by far, and from a fixed start that is
    off the reference it would jump."""
    t = ref.t
    dt = float(t[1] - t[0])
    n = max(int(round(ramp_s / dt)), 1)
    # distance (in knots) of every knot to the nearest core knot
    k = np.arange(t.size)
    idx = np.flatnonzero(core)
    pos = np.searchsorted(idx, k)
    left = idx[np.clip(pos - 1, 0, idx.size - 1)]
    right = idx[np.clip(pos, 0, idx.size - 1)]
    dist = np.minimum(np.abs(k - left), np.abs(right - k))
    s = np.clip(1.0 - dist / n, 0.0, 1.0)
    lam = s * s * (3 - 2 * s)                                  # smoothstep
    ride = ride_states(kin, base)
    dev = (ride[:, :6] - ref.pose) * lam[:, None]
    d = _quasi_interpolant(dev, m, d_fixed.shape[0])
    # the start exactly: the blended deviation's state at the first knot
    d[:3] = initial_control_points(lam[0] * (ride[0] - ref.state(0)), m * dt)
    if not free_cp[:3].any():       # a fixed start: leave it smoothly, not by a jump
        d = fade_join(d_fixed, d, 3, join_s / (m * dt))
    return np.where(free_cp[:, None], d, d_fixed)


def _ride_share(given: np.ndarray, ride: np.ndarray, rows: np.ndarray,
                share_min: float) -> np.ndarray:
    """(6,) per DOF, the least-squares share of the ride guess's deviation ``ride``
    (ncp, 6) that the plan ``given`` (ncp, 6) took on the control points ``rows``, in
    [``share_min``, 1] (1 where the ride does not deviate there).

    A receding window's new stretch starts from riding the base, far from the plan of a
    disturbance beyond the envelope (that plan gives up part of the ride's deviation:
    0.14-1 per DOF on a 4x envelope log).  The previous window's plan over the overlap
    says how much; the same share of the ride is a start nearer the solution."""
    num = np.sum(given[rows] * ride[rows], axis=0)
    den = np.sum(ride[rows] ** 2, axis=0)
    share = np.divide(num, den, out=np.ones(6), where=den > 0)
    return np.clip(share, share_min, 1.0)


def fade_join(given: np.ndarray, fill: np.ndarray, n: int, fade: float) -> np.ndarray:
    """Control points (ncp, 6): ``given[:n]``, then ``fill`` reached over ``fade``
    control intervals by a quintic (value, slope and curvature of the mismatch at the
    seam taken to zero, each continuous): a plain offset kept the positions continuous
    but not the slope, and the acceleration's jump at the seam broke the jerk limits
    by up to 13x, which the SQP's first iterations spent their steps undoing."""
    out = np.array(fill, float)
    out[:n] = given[:n]
    if n < 3 or n >= out.shape[0]:
        return out
    e = given[n - 3:n] - fill[n - 3:n]
    e0, e1, e2 = e[2], 0.5 * (3 * e[2] - 4 * e[1] + e[0]), e[2] - 2 * e[1] + e[0]
    F = max(float(fade), 3.0)
    u = np.arange(1, out.shape[0] - n + 1, dtype=float)
    tau = np.minimum(u / F, 1.0)[:, None]
    h0 = 1 - tau**3 * (10 - 15 * tau + 6 * tau**2)
    h1 = tau - tau**3 * (6 - 8 * tau + 3 * tau**2)
    h2 = 0.5 * tau**2 * (1 - tau)**3
    out[n:] += e0 * h0 + e1 * F * h1 + e2 * F**2 * h2
    return out


def initial_guess(kin, ref, base, opts, probe: Transcription, g0, bad_knots, free_cp,
                   off_start: bool, guess) -> np.ndarray:
    """Control points (ncp, 6) to start the solvers from: ``guess`` where given (finite
    rows), else exact inversion where it breaks the limits only mildly, else riding the
    base at home there (see _ride_guess)."""
    m, dt, ncp, d_fixed = probe.m, probe.dt, probe.ncp, probe.d_fixed
    kv0, jv0 = probe.all_row_values(g0)
    mild = max(kv0.max(initial=0.0), jv0.max(initial=0.0)) < opts.sqp.mild
    given = np.zeros(ncp, bool) if guess is None else np.all(np.isfinite(guess), axis=1)
    if given.all():
        return np.asarray(guess, float)
    if mild and not off_start:
        fill = d_fixed
    else:
        core = bad_knots.copy()
        core[0] |= off_start            # a start off the reference rides out of it
        fill = _ride_guess(kin, ref, base, core, free_cp, d_fixed, m, opts.buffer,
                           opts.sqp.join_s)
    if guess is None:
        return fill
    if given.any():
        # continue from the given points (the previous window's overlap): the fill,
        # scaled to the share of the ride the given plan took, joins the last of them
        # over join_s (:class:`~.settings.SQPSettings`)
        n = int(np.flatnonzero(given)[-1]) + 1
        fill = fill * _ride_share(guess, fill, given & free_cp, opts.sqp.share_min)
        fill = fade_join(np.where(given[:, None], guess, fill), fill, n,
                     opts.sqp.join_s / (m * dt))
    return np.where(given[:, None], guess, fill)
