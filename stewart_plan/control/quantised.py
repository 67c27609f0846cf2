"""The forecast of a base motion measured in coarse steps: a Kalman filter in front of the
predictor.

A telegram format that sends heave in whole centimetres (:data:`.telegrams.RESOLUTION`)
turns a model-scale sea into a staircase.  Fitted and iterated on the staircase, the
AR forecast's spline carries the steps into its rate and acceleration, and the MPC's
QP, whose leg speed, acceleration and jerk rows see them, fails on them.
:class:`Filtered` runs, per DOF measured in steps of q > 0, a Kalman filter on a
constant-acceleration model (state: pose, rate, acceleration, driven by a white jerk)
whose measurement noise is the rounding's own, ``q² / 12`` (a uniform error of ±q/2),
plus the MRU's noise.  The predictor it wraps forecasts from the filtered poses.  The
near-term estimate (the fast loop's, a few samples ahead) stays the one of the
measurements as they came, through a second copy of the predictor told the rounding's
variance (so the steps count as noise there from the first sample, and the forecasts
of the lag grid's phases are averaged): that lands below the rounding's own error,
where the filter's estimate lags (20-25 % further off 40 ms ahead).

The white jerk's spectral density is the motion's own, from the measurements: the
density whose third differences at a stride h have the variance the measurements'
have, less the steps' share (20 q² / 12 for white rounding errors),
``(var(Δ³_h y) - 20 R) / (11/20 h⁵)``, at the shortest stride of :data:`STRIDES_S`
where the steps' share is at most a tenth.  On the model-scale sea state the filter's
crossover ``(S / (R T))^(1/6)`` (T the sample period) comes out at 5-8 rad/s, within
10 % of the one from the true motion's third differences at the same stride.
It is estimated once :data:`MIN_HISTORY_S` of measurements are in, then every
:data:`REESTIMATE_S`, on the last :data:`JERK_WINDOW_S`; until then the density is
the one of a crossover at :data:`PRIOR_CROSSOVER_RAD_S`, ``R T ω_c⁶`` (where a white
jerk's spectrum meets that of white measurement noise of two-sided density R T).
Causal and deterministic: each measurement is used once, in order.  A format with no
step (csv) is not wrapped (:func:`estimator_for`): its runs are the predictor's alone.
"""
from __future__ import annotations

import copy

import numpy as np

from .predictors import Prediction, Predictor, make_predictor
from .telegrams import RESOLUTION

__all__ = ["Filtered", "estimator_for", "filtered_for", "measurement_variance", "ca_model",
           "jerk_density", "STRIDES_S", "REESTIMATE_S", "JERK_WINDOW_S", "MIN_HISTORY_S",
           "PRIOR_CROSSOVER_RAD_S"]

#: the measurements the jerk density is estimated on, s
JERK_WINDOW_S = 60.0
#: strides at which the measurements' third differences are tried, s
STRIDES_S = (0.1, 0.2, 0.3, 0.5, 0.75, 1.0)
#: measurements between two estimates of the jerk density, s
REESTIMATE_S = 5.0
#: measurements before the first estimate, s (shorter histories gave crossovers from
#: 1 to 24 rad/s on the model-scale sea, where 5 s and more give 5-8)
MIN_HISTORY_S = 5.0
#: the filter's crossover until then, rad/s: 1 Hz, above a ship's motion even at model
#: scale 1:10 (the estimates on the model-scale sea: 5-8 rad/s)
PRIOR_CROSSOVER_RAD_S = 2.0 * np.pi
#: the variance of the third difference of a white jerk of unit density at stride h,
#: over h⁵ (the autocorrelation of the quadratic B-spline at 0)
_D3_WHITE_JERK = 11.0 / 20.0
#: ... and of white measurement errors of unit variance (1 + 9 + 9 + 1)
_D3_WHITE_NOISE = 20.0


def measurement_variance(resolution, noise) -> np.ndarray:
    """(6,) measurement variance per DOF, SI²: ``q² / 12 + noise²`` where the format
    rounds (``resolution`` (6,) the step q, m and rad; 0: full precision or not
    carried), 0 elsewhere (those DOFs are not filtered); ``noise`` (6,) the MRU's noise
    standard deviation, SI."""
    q = np.asarray(resolution, float)
    n = np.broadcast_to(np.asarray(noise, float), q.shape)
    return np.where(q > 0, q ** 2 / 12.0 + n ** 2, 0.0)


def ca_model(dt: float, jerk_psd) -> tuple[np.ndarray, np.ndarray]:
    """The constant-acceleration model over ``dt`` s: the transition F (3, 3) and the
    process noise Q (D, 3, 3) of a white jerk of spectral density ``jerk_psd`` (D,)
    (SI² / s⁵ · s: m²/s⁵ for a position)."""
    T = float(dt)
    F = np.array([[1.0, T, T * T / 2], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    Q1 = np.array([[T ** 5 / 20, T ** 4 / 8, T ** 3 / 6],
                   [T ** 4 / 8, T ** 3 / 3, T ** 2 / 2],
                   [T ** 3 / 6, T ** 2 / 2, T]])
    return F, np.asarray(jerk_psd, float)[:, None, None] * Q1[None]


def jerk_density(y: np.ndarray, period: float, variance) -> np.ndarray:
    """The white-jerk spectral density (D,) of the measured motion ``y`` (n, D), sampled
    every ``period`` s with measurement variance ``variance`` (D,): see the module.
    Where no stride the history spans shows the motion well above its steps, the
    estimate at the longest stride it spans; NaN where it spans none."""
    y = np.asarray(y, float)
    R = np.asarray(variance, float)
    out = np.full(y.shape[1], np.nan)
    last = None
    for h_s in STRIDES_S:
        s = max(1, int(round(h_s / period)))
        if y.shape[0] <= 6 * s:              # at least 3 strides of third differences
            break
        h = s * period
        d3 = y[3 * s:] - 3 * y[2 * s:-s] + 3 * y[s:-2 * s] - y[:-3 * s]
        v = np.var(d3, axis=0)
        # a motion at rest keeps a millionth of the steps' own: a filter that can start
        last = np.maximum(v - _D3_WHITE_NOISE * R, 1e-6 * _D3_WHITE_NOISE * R) / \
            (_D3_WHITE_JERK * h ** 5)
        take = np.isnan(out) & (_D3_WHITE_NOISE * R <= 0.1 * v)
        out[take] = last[take]
    if last is None:
        return out
    return np.where(np.isnan(out), last, out)


class Filtered(Predictor):
    """``inner`` (a :class:`.predictors.Predictor`) forecasting from the measurements
    filtered, on the DOFs where ``variance`` (6,) is positive, by a constant-
    acceleration Kalman filter with that measurement variance (see the module).

    :meth:`predict` is the inner predictor's forecast; :meth:`near_term` is that of a
    copy of it (``raw``) fed the measurements as they came.  :attr:`history` is the
    inner predictor's: the filtered poses.
    """

    def __init__(self, inner: Predictor, variance):
        # its own history: the measurements as they came, over the jerk's window
        super().__init__(keep_s=JERK_WINDOW_S)
        self.inner = inner
        self.raw = copy.deepcopy(inner)
        self.name = inner.name
        self.confidence_tau_s = inner.confidence_tau_s
        self.variance = np.asarray(variance, float)
        self.dofs = np.flatnonzero(self.variance > 0)
        if hasattr(self.raw, "noise_variance"):    # the steps judged as noise there
            self.raw.noise_variance = self.variance
        D = self.dofs.size
        self.jerk_psd: np.ndarray | None = None    # (D,), None until estimated
        self._x = np.zeros((D, 3))                 # pose, rate, acceleration per DOF
        self._P = np.zeros((D, 3, 3))
        self._tk = -np.inf                         # time of the filter's state, s
        self._t_est = -np.inf                      # time of the last estimate, s
        self._first_t = None
        self._model: tuple[float, np.ndarray, np.ndarray] | None = None

    def observe(self, t, pose) -> None:
        t = float(t)
        pose = np.array(pose, float)
        self.raw.observe(t, pose)
        Predictor.observe(self, t, pose)
        if self._first_t is None:
            self._first_t = t
        if self.dofs.size:
            if self.jerk_psd is None and self._n >= 2:
                T = float(np.median(np.diff(self.measured[0])))
                self.jerk_psd = self.variance[self.dofs] * T * PRIOR_CROSSOVER_RAD_S ** 6
            if t - self._first_t >= MIN_HISTORY_S - 1e-9 and \
                    t - self._t_est >= REESTIMATE_S - 1e-9:
                self._estimate(t)
            if self.jerk_psd is not None:
                pose = pose.copy()
                pose[self.dofs] = self._update(t, pose[self.dofs])
        self.inner.observe(t, pose)

    def _estimate(self, t: float) -> None:
        ts, qs = self.measured
        if ts.size < 8:
            return
        period = float(np.median(np.diff(ts)))
        q = jerk_density(qs[:, self.dofs], period, self.variance[self.dofs])
        if np.all(np.isfinite(q)):
            self.jerk_psd = q
            self._model = None
            self._t_est = t

    def _update(self, t: float, y: np.ndarray) -> np.ndarray:
        R = self.variance[self.dofs]
        if not np.isfinite(self._tk):
            # the first sample filtered: the pose as measured, rate and acceleration
            # unknown (wide: a sea's 0.1 m/s and 1 m/s² are well inside them)
            self._x[:] = 0.0
            self._x[:, 0] = y
            self._P[:] = np.diag([0.0, 1.0, 100.0])[None]
            self._P[:, 0, 0] = R
            self._tk = t
            return y.copy()
        dt = t - self._tk
        if dt > 0:
            F, Q = self._transition(dt)
            self._x = self._x @ F.T
            self._P = F[None] @ self._P @ F.T[None] + Q
            self._tk = t
        S = self._P[:, 0, 0] + R                   # (D,) innovation variance
        K = self._P[:, :, 0] / S[:, None]          # (D, 3)
        self._x += K * (y - self._x[:, 0])[:, None]
        self._P -= K[:, :, None] * self._P[:, 0, None, :]
        return self._x[:, 0].copy()

    def _transition(self, dt: float):
        m = self._model
        if m is None or abs(m[0] - dt) > 1e-12:
            F, Q = ca_model(dt, self.jerk_psd)
            self._model = m = (dt, F, Q)
        return m[1], m[2]

    @property
    def history(self):
        return self.inner.history

    @property
    def measured(self) -> tuple[np.ndarray, np.ndarray]:
        """(times (n,), poses (n, 6)) of the last :data:`JERK_WINDOW_S` of measurements."""
        return Predictor.history.fget(self)

    @property
    def count(self) -> int:
        return self.inner.count

    @property
    def last_time(self) -> float:
        return self.inner.last_time

    def predict(self, t) -> Prediction:
        """The inner predictor's forecast, from the filtered poses."""
        return self.inner.predict(t)

    def near_term(self, t) -> Prediction:
        """The estimate a few samples ahead at times t (K,), from the measurements as
        they came (the predictor's own ``near_term``, or its forecast)."""
        near = getattr(self.raw, "near_term", None)
        return near(t) if near is not None else self.raw.predict(t)


def filtered_for(settings, inner: Predictor) -> Predictor:
    """``inner`` wrapped in a :class:`Filtered` on the DOFs that ``settings``'
    ``mru_format`` rounds (variance :func:`measurement_variance` of its step and
    ``settings.noise``); ``inner`` itself when the format rounds none (csv) or for the
    oracle, which measures nothing."""
    step = RESOLUTION[getattr(settings, "mru_format", "csv")]
    if inner.name == "oracle" or not np.any(step > 0):
        return inner
    return Filtered(inner, measurement_variance(step, settings.noise))


def estimator_for(settings, motion=None) -> Predictor:
    """What the controller measures the base with: the predictor ``settings`` asks for
    (:func:`.predictors.make_predictor`), behind the filter where ``settings``'
    ``mru_format`` rounds (:func:`filtered_for`)."""
    return filtered_for(settings, make_predictor(settings, motion))
