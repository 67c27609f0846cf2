"""Base-motion predictors: the future base pose from past (delayed, noisy) measurements.

Every predictor keeps the measurements it was given (:meth:`Predictor.observe`, MRU
time ``t`` in s and the base pose (6,) in m, rad) and returns, for a set of future times,
the predicted pose with its rate and acceleration (:meth:`Predictor.predict`, a
:class:`~stewart_plan.motion.Trajectory`-like :class:`Prediction` of (K, 6) arrays).
Only :class:`Oracle` looks at the true motion: it measures what prediction is worth.

* :class:`Hold`: the last measured pose, at rest.
* :class:`ConstantVelocity`: a straight line fitted to the last ``fit_s`` of samples.
* :class:`Autoregressive`: per DOF, an AR(p) model with lags ``step`` s apart (p growing
  with the history, up to ``order``), fitted by least squares on a sliding window
  (refitted every ``refit_s``), iterated forward,
  and interpolated by a C2 cubic spline through the forecast points (whose
  derivatives give the rate and acceleration).  The standard tool for short-term ship-motion
  prediction (e.g. Triantafyllou et al. 1983; Yumori 1981).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
# at import, not at the first AR forecast: importing scipy.interpolate took 0.27 s, a
# control tick 2.4 s into a run (the first with enough history for the AR fit)
from scipy.interpolate import CubicSpline

__all__ = ["Prediction", "Predictor", "Hold", "ConstantVelocity", "Autoregressive", "Oracle",
           "make_predictor"]


@dataclass(frozen=True)
class Prediction:
    """Predicted base motion at times ``t`` (K,): ``pose``, ``rate``, ``acc`` (K, 6) SI."""

    t: np.ndarray
    pose: np.ndarray
    rate: np.ndarray
    acc: np.ndarray


class Predictor:
    """Keeps the measurement history; subclasses implement :meth:`predict`.

    ``keep_s``: how much history is kept (older samples are dropped).
    """

    name = "predictor"
    #: lead time (s) at which the MPC would weight the forecast's deviation cost by 1/2
    #: (1 / (1 + (lead / tau)^2)); None: a flat cost.  Off: on the beyond-envelope sea
    #: state (AR, 20 s, base seeds 5-8) the mean z residual was 18.6 mm flat, 20.3 mm
    #: with tau = 1 s or 2 s (the forecast's error at 1 s is about a third of the
    #: signal): the limits ahead, not the cost, are what the far forecast steers.
    confidence_tau_s: float | None = None

    def __init__(self, keep_s: float = 1.0):
        self.keep_s = float(keep_s)
        self._t = np.empty(0)
        self._q = np.empty((0, 6))
        self._n = 0

    # the history lives in a buffer grown by doubling; the kept part is [_start:_n]
    def observe(self, t: float, pose) -> None:
        """Add one measurement (MRU time t in s, pose (6,) m, rad); times must increase."""
        if self._n == self._t.size:
            cap = max(64, 2 * self._t.size)
            start = self._first_kept()
            keep = self._n - start
            if keep * 2 > cap:
                cap = 2 * cap
            t_new, q_new = np.empty(cap), np.empty((cap, 6))
            t_new[:keep] = self._t[start:self._n]
            q_new[:keep] = self._q[start:self._n]
            self._t, self._q, self._n = t_new, q_new, keep
        self._t[self._n] = t
        self._q[self._n] = pose
        self._n += 1

    def _first_kept(self) -> int:
        if self._n == 0:
            return 0
        return int(np.searchsorted(self._t[:self._n], self._t[self._n - 1] - self.keep_s - 1e-9))

    @property
    def history(self) -> tuple[np.ndarray, np.ndarray]:
        """(times (n,), poses (n, 6)) of the kept measurements."""
        s = self._first_kept()
        return self._t[s:self._n], self._q[s:self._n]

    @property
    def count(self) -> int:
        return self._n

    @property
    def last_time(self) -> float:
        return float(self._t[self._n - 1]) if self._n else -np.inf

    def predict(self, t) -> Prediction:  # pragma: no cover - abstract
        raise NotImplementedError


class Hold(Predictor):
    """The last measured pose, held at rest."""

    name = "hold"

    def __init__(self):
        super().__init__(keep_s=0.0)

    def predict(self, t) -> Prediction:
        t = np.asarray(t, float)
        q = self._q[self._n - 1]
        z = np.zeros((t.size, 6))
        return Prediction(t, np.broadcast_to(q, (t.size, 6)).copy(), z, z.copy())


class ConstantVelocity(Predictor):
    """A straight line per DOF, fitted (least squares) to the last ``fit_s`` s of samples
    (at least two): the fit averages the noise out and its value at the last sample
    replaces the last raw sample."""

    name = "constant_velocity"

    def __init__(self, fit_s: float = 0.1):
        super().__init__(keep_s=fit_s)

    def predict(self, t) -> Prediction:
        t = np.asarray(t, float)
        ts, qs = self.history
        if ts.size < 2:
            ts, qs = self._t[max(0, self._n - 2):self._n], self._q[max(0, self._n - 2):self._n]
        if ts.size < 2:
            return Hold.predict(self, t)
        x = ts - ts[-1]
        X = np.column_stack([np.ones_like(x), x])
        coef, *_ = np.linalg.lstsq(X, qs, rcond=None)        # (2, 6)
        dt = (t - ts[-1])[:, None]
        pose = coef[0] + dt * coef[1]
        return Prediction(t, pose, np.broadcast_to(coef[1], pose.shape).copy(),
                          np.zeros_like(pose))


class Autoregressive(Predictor):
    """Per-DOF AR(p) with lags ``step`` s apart, fitted on the last ``window`` s.

    The order p grows with the history: one lag per ``samples_per_lag`` lag-spaced
    samples of the window, at least ``min(8, order)`` and at most ``order`` (at 50 Hz and
    0.1 s lags: 8 lags up to 5 s, 16 at 10 s, 30 from 18 s on).  A large order forecasts
    a sea better 1-1.5 s ahead than a small one, but fitted on a few seconds of history
    it overfits: the growing order is the small model while the history is short and the
    large one once it holds a few wave periods.

    The lag stride is ``step`` rounded to whole measurement periods (the median spacing
    of the history).  Each DOF is centred on its window mean and fitted by ridge-
    regularised least squares (a ridge of 1e-6 of the signal's energy keeps the fit
    unique on a motion at rest) on the forward equations
    (:func:`lagged_normal_equations`).  A model whose characteristic roots leave the unit circle is pulled back inside (all
    roots scaled by 0.999/max|root|), so forecasts never grow.
    The forecast is started from up to ``phases`` phases of the lag grid (the newest
    sample, the one before, ...) and, for the DOFs whose measurements are noise-dominated
    at the sampling rate (:meth:`noise_dominated`), averaged over them; the others use
    the newest phase only.  The model is refitted every ``refit_s`` s of measurements;
    the forecast starts from the newest samples at every call.  Until the window holds
    enough samples (3 p lags) it predicts like :class:`ConstantVelocity`.
    """

    name = "ar"

    def __init__(self, order: int = 30, window: float = 60.0, step: float = 0.1,
                 refit_s: float = 0.5, phases: int = 5, samples_per_lag: int = 6):
        super().__init__(keep_s=window)
        self.order = int(order)
        self.window = float(window)
        self.step = float(step)
        self.refit_s = float(refit_s)
        self.phases = int(phases)
        self.samples_per_lag = int(samples_per_lag)
        self._noisy = np.zeros(6, bool)
        self._fit_time = -np.inf
        self._fit_stride = 0
        self._cv = ConstantVelocity()
        self.last_coefficients: np.ndarray | None = None   # (6, p), for inspection
        #: (6,) the measurements' known noise variance, SI² (None: judged from them)
        self.noise_variance: np.ndarray | None = None

    def observe(self, t, pose) -> None:
        super().observe(t, pose)
        self._cv.observe(t, pose)

    def order_for(self, n_samples: int, stride: int) -> int:
        """The order used with ``n_samples`` in the window at lag stride ``stride``."""
        grown = (n_samples // max(stride, 1)) // self.samples_per_lag
        return int(min(self.order, max(min(8, self.order), grown)))

    def _fit(self, x: np.ndarray, s: int, p: int) -> np.ndarray:
        """AR coefficients (6, p) for centred series x (n, 6) at lag stride s."""
        XtX, XtY, YtY = lagged_normal_equations(x, s, p)
        ridge = 1e-6 * YtY + 1e-18
        XtX = XtX + ridge[:, None, None] * np.eye(p)[None]
        a = np.linalg.solve(XtX, XtY[..., None])[..., 0]   # (6, p)
        # characteristic roots: z^p - a1 z^(p-1) - ... - ap
        comp = np.zeros((6, p, p))
        comp[:, 0, :] = a
        if p > 1:
            comp[:, 1:, :-1] = np.eye(p - 1)
        rho = np.max(np.abs(np.linalg.eigvals(comp)), axis=1)
        scale = np.where(rho > 0.999, 0.999 / np.maximum(rho, 1e-300), 1.0)
        a = a * scale[:, None] ** np.arange(1, p + 1)[None, :]
        return a

    def predict(self, t) -> Prediction:
        t = np.asarray(t, float)
        ts, qs = self.history
        if ts.size < 3:
            return self._cv.predict(t)
        period = float(np.median(np.diff(ts)))
        s = max(1, int(round(self.step / period))) if period > 0 else 1
        p = self.order_for(ts.size, s)
        if ts.size < 3 * p * s + 1:
            return self._cv.predict(t)
        mean = qs.mean(axis=0)
        x = qs - mean
        # the model changes slowly: refit every refit_s (the forecast uses the newest
        # samples at every call), or when the order grows
        if ts[-1] - self._fit_time >= self.refit_s - 1e-9 or s != self._fit_stride or \
                self.last_coefficients is None or self.last_coefficients.shape[1] != p:
            self.last_coefficients = self._fit(x, s, p)
            self._fit_time, self._fit_stride = ts[-1], s
            self._noisy = self.noise_dominated(x, variance=self.noise_variance)
        a = self.last_coefficients
        h = s * period
        # one forecast per phase of the lag grid (the newest sample, the one before, ...
        # up to s - 1 back), averaged: the phases' measurement noise is independent, so
        # the mean forecast's noise (and its spline's rate and acceleration, which
        # amplify it by 1/h and 1/h^2) drops by up to sqrt(phases)
        F = max(1, min(s, self.phases, ts.size - 3 * p * s)) if self._noisy.any() else 1
        newest = ts.size - 1 - np.arange(F)                # (F,)
        idx = newest[:, None] - s * np.arange(p)[None, :]  # (F, p), newest first
        n_ahead = int(np.ceil((t[-1] - ts[newest[-1]]) / h)) + 1
        # forecast: the series extended sample by sample (n_ahead ~ horizon / step, a few
        # tens of dot products of length p per DOF and phase)
        ext = np.empty((F, 6, p + n_ahead))
        ext[:, :, :p] = x[idx[:, ::-1]].transpose(0, 2, 1)  # oldest .. newest
        ar = a[:, ::-1][None]                              # coefficient of the oldest first
        for j in range(n_ahead):
            ext[:, :, p + j] = np.sum(ar * ext[:, :, j:j + p], axis=2)
        # per DOF: the mean of the phases where noise dominates, else the newest phase
        # alone (an older phase's forecast is that much staler)
        w = np.zeros((F, 6))
        w[0] = 1.0
        if F > 1:
            w[:, self._noisy] = 1.0 / F
        pose = np.zeros((t.size, 6))
        rate = np.zeros((t.size, 6))
        acc = np.zeros((t.size, 6))
        for f in range(F):
            if not np.any(w[f]):
                continue
            # each phase's spline through the forecast points it needs only (the same
            # spline as a forecast of that phase alone)
            tf = ts[newest[f]]
            n_f = p + int(np.ceil((t[-1] - tf) / h)) + 1
            knots_q = ext[f, :, :n_f].T + mean             # at t_f + h * (j - (p - 1))
            pf, rf, af = _spline_eval(knots_q, tf - (p - 1) * h, h, t)
            pose += w[f] * pf
            rate += w[f] * rf
            acc += w[f] * af
        return Prediction(t, pose, rate, acc)

    def near_term(self, t) -> Prediction:
        """The forecast at times t (K,) a few samples ahead: :func:`local_polynomial` on
        the DOFs whose measurements are not noise-dominated (as of the last fit, or of
        the history before it), this forecast on the others."""
        t = np.asarray(t, float)
        far = self.predict(t)
        ts, qs = self.history
        if ts.size < 9:
            return far
        near = local_polynomial(ts, qs, t)
        # before the first fit (which judges the noise with it), from the history so far
        noisy = self._noisy if self.last_coefficients is not None else \
            self.noise_dominated(qs - qs.mean(axis=0), variance=self.noise_variance)
        keep = ~noisy
        for a, b in ((far.pose, near.pose), (far.rate, near.rate), (far.acc, near.acc)):
            a[:, keep] = b[:, keep]
        return far

    @staticmethod
    def noise_dominated(x: np.ndarray, n: int = 100, variance=None) -> np.ndarray:
        """(6,) bool: the DOFs whose sample-to-sample curvature is mostly measurement
        noise, from the last ``n`` samples of x (n, 6).  For white noise the 4th
        difference has 70/6 times the variance of the 2nd; for a motion smooth at the
        sampling rate it has almost none.  So var(d4) / var(d2) * 6/70 estimates the
        noise's share of the 2nd difference; above one half the DOF is noisy.  Where
        the measurement variance is known (``variance`` (6,) SI², the rounding of a
        telegram format: :attr:`noise_variance`), its share, 6 variance / var(d2),
        counts too: a short staircase that sits on one step has no difference at all,
        and is not a motion at rest."""
        y = x[-n:]
        if y.shape[0] < 9:
            return np.zeros(6, bool)
        v2 = np.var(np.diff(y, 2, axis=0), axis=0)
        v4 = np.var(np.diff(y, 4, axis=0), axis=0)
        noisy = v4 * 6.0 > 0.5 * 70.0 * np.maximum(v2, 1e-300)
        if variance is not None:
            noisy |= 6.0 * np.asarray(variance, float) > 0.5 * v2
        return noisy


def lagged_normal_equations(x: np.ndarray, s: int, p: int):
    """Normal equations of the AR(p) least-squares fit with lag stride s on the centred
    series x (n, 6): every sample r = p s .. n-1 is one equation x[r] = sum_i a_i
    x[r - s i].  Returns X'X (6, p, p), X'y (6, p) and y'y (6,).

    Per DOF, Z = [y, X] is a strided window view copied once (a fancy-index gather of X
    cost more than the products) and Z'Z one BLAS product: about 3 ms for 30 lags on
    60 s of 50 Hz samples, against 10-25 ms for numpy's batched product of X'X."""
    xt = np.ascontiguousarray(x.T)                          # (6, n)
    M = np.empty((6, p + 1, p + 1))
    for d in range(6):
        W = sliding_window_view(xt[d], p * s + 1)[:, ::s]   # (m, p+1): x[r - p s] .. x[r]
        Z = np.ascontiguousarray(W[:, ::-1])                # x[r], x[r - s], ..., x[r - p s]
        M[d] = Z.T @ Z
    return M[:, 1:, 1:], M[:, 1:, 0], M[:, 0, 0]


_SPLINE_CACHE: dict = {}


def _spline_eval(q: np.ndarray, t0: float, h: float, t: np.ndarray):
    """The not-a-knot cubic spline (C2, as scipy's CubicSpline) through uniform
    samples q (n, 6) at t0 + h*j, with its first two derivatives, at times t (K,).

    The spline is linear in the samples, so the three (K, n) evaluation matrices are
    built once per (n, h, query offsets) and cached: a prediction is then three small
    matrix products (~20 us instead of ~0.5 ms for a CubicSpline per call).  The
    acceleration must be continuous: a Catmull-Rom's jumps at the knots make the MPC's
    leg-jerk rows infeasible.
    """
    n = q.shape[0]
    u = np.round((np.asarray(t, float) - t0) / h, 9)
    key = (n, round(h, 12), u.tobytes())
    mats = _SPLINE_CACHE.get(key)
    if mats is None:
        spl = CubicSpline(np.arange(n, dtype=float), np.eye(n), axis=0)
        mats = (spl(u), spl(u, 1) / h, spl(u, 2) / h ** 2)
        if len(_SPLINE_CACHE) > 256:
            _SPLINE_CACHE.clear()
        _SPLINE_CACHE[key] = mats
    return mats[0] @ q, mats[1] @ q, mats[2] @ q


class Oracle(Predictor):
    """The true future: ``motion.evaluate(t)`` (exact pose, rate and acceleration)."""

    name = "oracle"

    def __init__(self, motion):
        super().__init__(keep_s=0.0)
        self.motion = motion

    def predict(self, t) -> Prediction:
        tr = self.motion.evaluate(np.asarray(t, float))
        return Prediction(np.asarray(t, float), np.array(tr.pose), np.array(tr.rate),
                          np.array(tr.acc))


def make_predictor(settings, motion=None) -> Predictor:
    """The predictor ``settings`` (a :class:`~stewart_plan.options.ControllerOptions`) asks
    for (``motion``: the true base motion, used only by ``"oracle"``)."""
    kind = settings.predictor
    if kind == "hold":
        return Hold()
    if kind == "constant_velocity":
        return ConstantVelocity()
    if kind == "ar":
        return Autoregressive(settings.ar_order, settings.ar_window_s,
                              settings.ar_step_s)
    if kind == "oracle":
        if motion is None:
            raise ValueError("the oracle predictor needs the true motion")
        return Oracle(motion)
    raise ValueError(f"unknown predictor {kind!r}")


def local_polynomial(ts: np.ndarray, qs: np.ndarray, t: np.ndarray, n: int = 8,
                     degree: int = 3) -> Prediction:
    """The least-squares polynomial of ``degree`` through the last ``n`` samples (times
    ts (m,), poses qs (m, 6)), evaluated with its rate and acceleration at times t (K,).

    The short-term estimate a few samples ahead: on the model-scale sea state a cubic
    on the last 8 samples at 50 Hz is 0.002 mm off 40 ms ahead, and its rate agrees
    with its positions from one call to the next, where the AR spline's rate (0.1 s
    knots) was 1 mm/s off 60 ms ahead.  It amplifies measurement noise, so
    :class:`Autoregressive` uses it on DOFs whose measurements are not noise-dominated
    only (:meth:`Autoregressive.near_term`)."""
    t = np.asarray(t, float)
    ts, qs = ts[-n:], qs[-n:]
    degree = min(degree, ts.size - 1)
    if degree < 1:
        return Hold.predict(_Held(qs[-1]), t)
    x = ts - ts[-1]
    X = np.vander(x, degree + 1, increasing=True)
    c, *_ = np.linalg.lstsq(X, qs, rcond=None)            # (degree + 1, 6)
    u = (t - ts[-1])[:, None]
    k = np.arange(degree + 1)[None, :]
    P = u ** k
    R = k * u ** np.maximum(k - 1, 0)
    A = k * (k - 1) * u ** np.maximum(k - 2, 0)
    return Prediction(t, P @ c, R @ c, A @ c)


class _Held(Predictor):
    def __init__(self, q):
        super().__init__(0.0)
        self.observe(0.0, q)
