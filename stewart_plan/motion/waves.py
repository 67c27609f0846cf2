"""Irregular seas: the JONSWAP spectrum, Froude scaling and the :class:`SeaState` base
motion they make with the response amplitude operators of :mod:`.rao`.

Sea states are long-crested (one wave direction), linear, and at zero forward speed
(the wave frequency is the encounter frequency); see the README's Limitations.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from .. import files
from ..errors import input_error
from .rao import (BUILTIN_PREFIX, DEFAULT_RAO, G, HeadingRAOTable, ParametricRAO, RAOTable,
                  as_rao_table, builtin_rao_tables, load_rao_csv, load_rao_file, rao_matrix)
from .trajectory import LINEAR, BaseMotion, Trajectory, pose6, readonly, times

# the RAO names are re-exported: they were defined here before motion/rao.py existed
__all__ = ["jonswap", "ParametricRAO", "DEFAULT_RAO", "RAOTable", "load_rao_csv",
           "HeadingRAOTable", "load_rao_file", "builtin_rao_tables", "BUILTIN_PREFIX",
           "FroudeScale", "froude_scale", "FroudeScaled", "SeaState", "G"]


_SHAPE_CACHE: dict[float, float] = {}


def _jonswap_shape(x: np.ndarray, gamma: float) -> np.ndarray:
    """Unnormalised JONSWAP shape in x = omega / omega_p (PM shape times peak enhancement)."""
    x = np.asarray(x, float)
    out = np.zeros_like(x)
    pos = x > 0
    xp = x[pos]
    sigma = np.where(xp <= 1.0, 0.07, 0.09)
    r = np.exp(-((xp - 1.0) ** 2) / (2 * sigma ** 2))
    out[pos] = xp ** -5 * np.exp(-1.25 * xp ** -4) * gamma ** r
    return out


def _jonswap_shape_integral(gamma: float) -> float:
    """Integral over x in (0, inf) of the shape, by fine quadrature plus the analytic tail."""
    if gamma not in _SHAPE_CACHE:
        # below x = 0.3 the shape is < exp(-154): nothing; above x = 20 it is the
        # PM tail x^-5 (gamma^r = 1 to double precision there), integral 20^-4 / 4.
        x = np.linspace(0.3, 20.0, 400_001)
        y = _jonswap_shape(x, gamma)
        core = float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x)))
        _SHAPE_CACHE[gamma] = core + 20.0 ** -4 / 4.0
    return _SHAPE_CACHE[gamma]


def jonswap(omega, hs_m: float, tp_s: float, gamma: float = 3.3) -> np.ndarray:
    """JONSWAP wave spectrum S(omega) in m²·s/rad at angular frequencies omega (rad/s).

    ``S = C * omega^-5 * exp(-5/4 (omega_p/omega)^4) * gamma^r``,
    ``r = exp(-(omega - omega_p)² / (2 sigma² omega_p²))``, sigma = 0.07 for
    omega <= omega_p and 0.09 above, omega_p = 2 pi / Tp; C is chosen
    numerically so that the zeroth moment m0 = integral of S satisfies
    4 sqrt(m0) = Hs exactly (to quadrature accuracy, ~1e-9), for any gamma >= 1
    (gamma = 1 is Pierson-Moskowitz).
    """
    if not (hs_m > 0 and tp_s > 0 and gamma >= 1):
        raise input_error(f"need hs_m > 0, tp_s > 0, gamma >= 1; got {hs_m}, {tp_s}, {gamma}",
                          key="jonswap")
    wp = 2 * math.pi / tp_s
    x = np.asarray(omega, float) / wp
    # S(omega) d omega = (Hs²/16) * shape(x) / I dx  with dx = d omega / wp
    return (hs_m ** 2 / 16.0) * _jonswap_shape(x, gamma) / (_jonswap_shape_integral(gamma) * wp)


_BLAS_CONTROLLER = None


def _one_blas_thread():
    """A context holding BLAS to one thread.  The controller (which finds the loaded
    libraries, about 1 ms) is made once: the closed loop's true-future predictor
    evaluates a sea state every tick, where 1 ms is 5 % of a 50 Hz tick."""
    global _BLAS_CONTROLLER
    if _BLAS_CONTROLLER is None:
        from threadpoolctl import ThreadpoolController
        _BLAS_CONTROLLER = ThreadpoolController()
    return _BLAS_CONTROLLER.limit(limits=1, user_api="blas")


@dataclass(frozen=True)
class FroudeScale:
    """Factors that take full-scale quantities to a 1:lam model (multiply by them).

    Froude similarity keeps g: lengths x 1/lam, times x 1/sqrt(lam),
    frequencies x sqrt(lam), angles x 1, linear speeds x 1/sqrt(lam), linear
    accelerations x 1, angular rates x sqrt(lam), angular accelerations x lam.
    """

    lam: float
    length: float
    time: float
    frequency: float
    angle: float = 1.0

    @property
    def pose(self) -> np.ndarray:
        """(6,) factors on a pose (length, length, length, 1, 1, 1)."""
        return np.where(LINEAR, self.length, self.angle)


def froude_scale(lam: float) -> FroudeScale:
    """Froude factors for a 1:lam model (lam > 0; lam = 1 is full scale)."""
    lam = files.finite_number(lam, "scale", positive=True, what="a scale 1:lam")
    return FroudeScale(lam, 1.0 / lam, 1.0 / math.sqrt(lam), math.sqrt(lam))


def _froude_apply(fs: FroudeScale, t: np.ndarray, full_eval) -> tuple:
    """Model-scale pose, rate, acc at model times t from full-scale ``full_eval(t_full)``.

    q_m(t) = P q_f(t / T) with T = fs.time, so q_m' = P q_f' / T, q_m'' = P q_f'' / T².
    """
    pose, rate, acc = full_eval(t / fs.time)
    P = fs.pose
    return pose * P, rate * (P / fs.time), acc * (P / fs.time ** 2)


@dataclass(frozen=True, eq=False)
class FroudeScaled(BaseMotion):
    """Any full-scale motion shown at model scale 1:lam (see :class:`FroudeScale`)."""

    motion: BaseMotion
    lam: float
    duration_s: float | None = None

    def evaluate(self, t) -> Trajectory:
        t = times(t)
        fs = froude_scale(self.lam)

        def full(tf):
            tr = self.motion.evaluate(tf)
            return tr.pose, tr.rate, tr.acc
        return Trajectory(t, *_froude_apply(fs, t, full), self)


_BAND = (0.4, 5.0)   # discretised band, in units of omega_p


@dataclass(frozen=True, eq=False)
class SeaState(BaseMotion):
    """Irregular-sea base motion: JONSWAP spectrum x RAOs, seeded, optionally Froude-scaled.

    Args (full-scale values):
        hs_m: significant wave height (m, > 0).
        tp_s: peak period (s, > 0).
        gamma: JONSWAP peak enhancement (>= 1; 1 = Pierson-Moskowitz).
        heading_deg: direction of wave travel relative to the vessel's x axis
            (0 following, 90 beam seas travelling to +y, 180 head seas).
        rao: None (the generic :data:`DEFAULT_RAO`), a mapping dof ->
            :class:`ParametricRAO` overriding some DOFs, an :class:`RAOTable` (one
            heading, taken as is), or a :class:`HeadingRAOTable` (or a
            :class:`stewart_plan.bem.RAOSet`), interpolated at ``heading_deg``.
        seed: seed of ``numpy.random.default_rng``.
        scale: Froude scale 1:lam of the output (1 = full scale).
        n_components: number M of wave components.
        offset: (6,) mean pose (m, rad), added at model scale.
        duration_s: horizon used by :meth:`grid` (model-scale s).

    Discretisation: the band 0.4..5 omega_p (it holds all but ~0.2% of the
    energy) is cut into M equal bins of width dw; component k sits at a
    uniformly random point of its bin (seeded jitter, which keeps the record
    from repeating every 2 pi / dw) with amplitude a_k = sqrt(2 S(omega_k) dw)
    and a uniformly random phase phi_k.  Draw order: M jitters, then M
    phases.  Wave elevation eta(t) = sum_k a_k cos(omega_k t + phi_k); DOF j
    responds with q_j(t) = offset_j + sum_k a_k |H_j| cos(omega_k t + phi_k +
    arg H_j) (zero forward speed: omega is also the encounter frequency).
    """

    hs_m: float
    tp_s: float
    gamma: float = 3.3
    heading_deg: float = 150.0
    rao: object = None
    seed: int = 0
    scale: float = 1.0
    n_components: int = 200
    offset: np.ndarray | None = None
    duration_s: float | None = None
    omega: np.ndarray = field(init=False, repr=False)       # (M,) rad/s, full scale
    amplitude: np.ndarray = field(init=False, repr=False)   # (M,) m, full scale
    phase: np.ndarray = field(init=False, repr=False)       # (M,) rad
    response: np.ndarray = field(init=False, repr=False)    # (6, M) complex a_k H_j

    def __post_init__(self):
        for name, kw, what in (("hs_m", dict(positive=True), "a wave height in m"),
                               ("tp_s", dict(positive=True), "a peak period in s"),
                               ("gamma", dict(at_least=1.0), "a peak enhancement"),
                               ("heading_deg", {}, "a heading in deg")):
            files.finite_number(getattr(self, name), name, what=what, **kw)
        files.finite_number(self.n_components, "n_components", integer=True, at_least=1,
                            what="a number of components")
        fs = froude_scale(self.scale)
        object.__setattr__(self, "offset", readonly(pose6(self.offset, "offset")))
        rng = np.random.default_rng(self.seed)
        m = int(self.n_components)
        wp = 2 * math.pi / self.tp_s
        lo, hi = _BAND[0] * wp, _BAND[1] * wp
        dw = (hi - lo) / m
        w = lo + (np.arange(m) + rng.uniform(size=m)) * dw
        phi = rng.uniform(0.0, 2 * math.pi, size=m)
        a = np.sqrt(2.0 * jonswap(w, self.hs_m, self.tp_s, self.gamma) * dw)
        object.__setattr__(self, "rao", as_rao_table(self.rao))
        H = rao_matrix(self.rao, w, math.radians(self.heading_deg))
        if isinstance(self.rao, (RAOTable, HeadingRAOTable)):
            s = jonswap(w, self.hs_m, self.tp_s, self.gamma)
            outside = (w < self.rao.omega[0]) | (w > self.rao.omega[-1])
            frac = float(s[outside].sum() / s.sum())
            if frac > 0.05:
                warnings.warn(f"{self.rao.source}: {100 * frac:.0f}% of the wave energy lies "
                              f"outside the RAO table's frequency range, where the response "
                              f"is taken as zero", stacklevel=2)
        object.__setattr__(self, "omega", readonly(w))
        object.__setattr__(self, "amplitude", readonly(a))
        object.__setattr__(self, "phase", readonly(phi))
        resp = a * H * np.exp(1j * phi)
        resp.setflags(write=False)
        object.__setattr__(self, "response", resp)
        object.__setattr__(self, "_fs", fs)

    def _full(self, tf: np.ndarray):
        """Full-scale pose, rate, acc (N, 6) at full-scale times tf (N,), without offset.

        The sums over the components are matrix products on one BLAS thread: their last
        bits depended on OpenBLAS's thread count (a Dask worker runs one, a shell all
        cores), and so did the plans of the same sea state."""
        pose = np.empty((tf.size, 6))
        rate = np.empty((tf.size, 6))
        acc = np.empty((tf.size, 6))
        C = self.response.T                              # (M, 6) complex
        w = self.omega
        with _one_blas_thread():
            for s in range(0, tf.size, 4096):            # bounded memory: N x M blocks
                E = np.exp(1j * np.outer(tf[s:s + 4096], w))
                pose[s:s + 4096] = (E @ C).real
                rate[s:s + 4096] = (E @ (1j * w[:, None] * C)).real
                acc[s:s + 4096] = (E @ (-(w ** 2)[:, None] * C)).real
        return pose, rate, acc

    def evaluate(self, t) -> Trajectory:
        """Pose, rate, acc at model-scale times t (s, (N,))."""
        t = times(t)
        pose, rate, acc = _froude_apply(self._fs, t, self._full)
        return Trajectory(t, pose + self.offset, rate, acc, self)

    def elevation(self, t) -> np.ndarray:
        """Wave elevation (N,) in m at the vessel's origin, at model scale and model times."""
        t = times(t)
        tf = t / self._fs.time
        with _one_blas_thread():                             # (see _full)
            return self._fs.length * (np.cos(np.outer(tf, self.omega) + self.phase)
                                      @ self.amplitude)
