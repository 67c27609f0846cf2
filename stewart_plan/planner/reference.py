"""What the upper platform should do: the reference, its washout, and how far a plan is from it.

A :class:`Reference` is the world pose, rate and acceleration the upper platform should
follow on the knot grid (SI, time first): a held pose (:func:`hold_reference`), a task
path (:func:`path_reference`), optionally following the base's slow motion on chosen
DOFs (:func:`apply_washout`).  :func:`residual_stats` measures a plan against it
(:class:`ResidualStats`, SI; :meth:`ResidualStats.to_report` gives the file units of
``report.json``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable

import numpy as np

from ..files import POSE_DOFS
from ..geometry import DEG
from ..intervals import run_bounds
from ..motion.trajectory import Trajectory
from ..tool_point import centre_states, tool_point_of, tool_residual

__all__ = ["Reference", "hold_reference", "path_reference", "apply_washout", "residual_stats",
           "ResidualStats", "DofResidual", "SI_TO_FILE"]

#: per-DOF factor from SI to file units: m -> mm (x, y, z), rad -> deg (rx, ry, rz)
SI_TO_FILE = np.array([1e3, 1e3, 1e3, 1 / DEG, 1 / DEG, 1 / DEG])


@dataclass(frozen=True, eq=False)
class Reference(Trajectory):
    """What the upper platform should do in {abs}: a :class:`~stewart_plan.motion.Trajectory`
    of the upper pose on the knot grid, (K,) times and (K, 6) pose, rate, acc (SI;
    validated and read-only as any trajectory).

    ``tool_point`` (3,) m in {U}, from the centre of the upper joint plane, or None (the
    centre): with it, the pose is the *tool point's* world pose (the point's position
    and the platform's orientation, :mod:`stewart_plan.tool_point`), and every residual
    is measured there (:meth:`residual`); :meth:`centre` is the platform centre's
    reference that puts the point on it.

    ``lever`` (K, 6) or None, the planner's own (set by
    :func:`~.attempts.plan_motion` on a centre's reference): where the tool point's cost
    is linearised, the angles (K, 3) rad and the second-order remainder (K, 3) m of the
    point's position there (:func:`~.cost.lever_terms`); None: about the reference's
    angles.
    """

    tool_point: np.ndarray | None = None
    lever: np.ndarray | None = None

    def __post_init__(self):
        super().__post_init__()
        object.__setattr__(self, "tool_point", tool_point_of(self.tool_point,
                                                             "Reference.tool_point"))
        if self.lever is not None:
            lever = np.array(self.lever, float)
            if lever.shape != (self.t.size, 6) or not np.all(np.isfinite(lever)):
                raise ValueError(f"Reference.lever must be ({self.t.size}, 6) finite")
            lever.setflags(write=False)
            object.__setattr__(self, "lever", lever)

    def window(self, sl: slice) -> "Reference":
        """The knots ``sl`` of the reference (a receding-horizon window)."""
        return Reference(self.t[sl], self.pose[sl], self.rate[sl], self.acc[sl],
                         tool_point=self.tool_point,
                         lever=None if self.lever is None else self.lever[sl])

    def centre(self) -> "Reference":
        """The reference of the upper platform's centre (no tool point) that holds the
        tool point on this one, exactly (pose, rate and acceleration); itself without a
        tool point."""
        if self.tool_point is None:
            return self
        pose, rate, acc = centre_states(self.pose, self.rate, self.acc, self.tool_point)
        return Reference(self.t, pose, rate, acc)

    def residual(self, upper: np.ndarray) -> np.ndarray:
        """(K, 6) SI: the tool point's pose for the upper poses ``upper`` (K, 6) minus
        the reference (upper - reference without a tool point)."""
        return tool_residual(upper, self.pose, self.tool_point)

    def state(self, k: int = 0) -> np.ndarray:
        """(18,) pose, rate and acceleration at knot ``k``."""
        return np.concatenate([self.pose[k], self.rate[k], self.acc[k]])


def hold_reference(t: np.ndarray, pose: np.ndarray, tool_point=None) -> Reference:
    """Hold a fixed world pose (6,) SI over the knot times (K,); with ``tool_point`` (3,)
    m in {U}, the pose of that point."""
    from ..errors import input_error
    from ..files import float_array
    t = np.asarray(t, float)
    pose = float_array(pose, "pose", "a pose (6,) in m and rad")
    if pose.size != 6:
        raise input_error(f"expected a pose (6,) in m and rad, got shape {pose.shape}",
                          key="pose")
    pose = pose.reshape(6)
    z = np.zeros((t.size, 6))
    return Reference(t, np.tile(pose, (t.size, 1)), z, z.copy(), tool_point=tool_point)


def path_reference(t: np.ndarray, pose: np.ndarray, rate: np.ndarray, acc: np.ndarray,
                   tool_point=None) -> Reference:
    """A task path in the world: (K, 6) pose, rate and acceleration on the knot times;
    with ``tool_point`` (3,) m in {U}, the path of that point."""
    return Reference(np.asarray(t, float), np.asarray(pose, float), np.asarray(rate, float),
                     np.asarray(acc, float), tool_point=tool_point)


def apply_washout(ref: Reference, base_pose: np.ndarray, dofs: Iterable[str],
                  cutoff_period: float) -> Reference:
    """Let the reference follow the base's slow motion on chosen DOFs.

    On each DOF in ``dofs`` the reference gains the output of a critically damped
    second-order low-pass filter (cut-off period ``cutoff_period`` s) of the base
    pose (K, 6), started at rest at the base's first value, so drift slower than the
    cut-off is followed and faster motion is compensated.  The filter states give the
    rate, and its ODE the acceleration, consistently.
    """
    dofs = list(dofs)
    if not dofs:
        return ref
    idx = [POSE_DOFS.index(d) for d in dofs]
    w = 2 * math.pi / cutoff_period
    t = ref.t
    u = np.asarray(base_pose, float)[:, idx]
    x = np.empty_like(u)
    v = np.empty_like(u)
    x[0] = u[0]
    v[0] = 0.0

    # RK4 with the input interpolated linearly inside each knot interval (a loop over
    # knots: each step needs the last, and it is a few arithmetic operations per knot)
    def f(xx, vv, uu):
        return vv, w * w * (uu - xx) - 2 * w * vv
    for k in range(t.size - 1):
        h = t[k + 1] - t[k]
        u0, u1 = u[k], u[k + 1]
        um = 0.5 * (u0 + u1)
        k1x, k1v = f(x[k], v[k], u0)
        k2x, k2v = f(x[k] + 0.5 * h * k1x, v[k] + 0.5 * h * k1v, um)
        k3x, k3v = f(x[k] + 0.5 * h * k2x, v[k] + 0.5 * h * k2v, um)
        k4x, k4v = f(x[k] + h * k3x, v[k] + h * k3v, u1)
        x[k + 1] = x[k] + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        v[k + 1] = v[k] + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    a = w * w * (u - x) - 2 * w * v
    pose, rate, acc = ref.pose.copy(), ref.rate.copy(), ref.acc.copy()
    pose[:, idx] += x
    rate[:, idx] += v
    acc[:, idx] += a
    return Reference(t, pose, rate, acc, tool_point=ref.tool_point)


@dataclass(frozen=True)
class DofResidual:
    """The residual (upper pose - reference) of one DOF, SI (m for x, y, z; rad for rx,
    ry, rz).

    ``dof`` its name (``"x"`` ... ``"rz"``); ``rms`` and ``max`` RMS and max |residual|
    over the samples; ``partial`` |residual| exceeds the tolerance somewhere;
    ``intervals`` ``(t_start_s, t_end_s, worst)`` of each maximal run of samples where it
    does (times of its first and last sample, ``worst`` the signed residual of largest
    magnitude in it).
    """

    dof: str
    rms: float
    max: float
    partial: bool
    intervals: tuple[tuple[float, float, float], ...] = ()

    @property
    def key(self) -> str:
        """Its key in ``report.json``: ``x_mm`` ... ``rz_deg``."""
        return f"{self.dof}_{'mm' if POSE_DOFS.index(self.dof) < 3 else 'deg'}"

    def to_report(self) -> dict:
        """``{"rms", "max", "partial", "intervals"}`` in file units (mm, deg)."""
        f = SI_TO_FILE[POSE_DOFS.index(self.dof)]
        return {"rms": float(self.rms * f), "max": float(self.max * f),
                "partial": self.partial,
                "intervals": [[t0, t1, float(w * f)] for t0, t1, w in self.intervals]}


@dataclass(frozen=True)
class ResidualStats:
    """The residual of a pose series against its reference, per DOF (SI).

    ``dofs`` the six :class:`DofResidual` in the order x, y, z, rx, ry, rz (also as the
    attributes ``x`` ... ``rz``).
    """

    dofs: tuple[DofResidual, ...]

    def __post_init__(self):
        if tuple(d.dof for d in self.dofs) != tuple(POSE_DOFS):
            raise ValueError(f"ResidualStats needs the DOFs {', '.join(POSE_DOFS)} in order")

    x = property(lambda self: self.dofs[0], doc="x (m)")
    y = property(lambda self: self.dofs[1], doc="y (m)")
    z = property(lambda self: self.dofs[2], doc="z (m)")
    rx = property(lambda self: self.dofs[3], doc="rx (rad)")
    ry = property(lambda self: self.dofs[4], doc="ry (rad)")
    rz = property(lambda self: self.dofs[5], doc="rz (rad)")

    @property
    def partial(self) -> bool:
        """Some DOF exceeds its tolerance somewhere."""
        return any(d.partial for d in self.dofs)

    def to_report(self) -> dict:
        """``report.json``'s residual: ``{"x_mm": {"rms", "max", "partial", "intervals"},
        ..., "rz_deg": {...}}`` in mm and deg."""
        return {d.key: d.to_report() for d in self.dofs}

    def partial_intervals(self) -> list[dict]:
        """``report.json``'s ``partial``: ``{"dof", "t_start_s", "t_end_s", "worst"}`` of
        every interval of every DOF (``dof`` the file key, ``worst`` in mm or deg)."""
        return [{"dof": d.key, "t_start_s": t0, "t_end_s": t1, "worst": w}
                for d in self.dofs for t0, t1, w in d.to_report()["intervals"]]


def residual_stats(t: np.ndarray, residual: np.ndarray, tol_m: float = 1e-6,
                   tol_rad: float = 1e-5, spec=None) -> ResidualStats:
    """RMS, max |residual| and the intervals out of tolerance of ``residual`` (K, 6) SI on
    the times ``t`` (K,) s, per DOF.

    A DOF is ``partial`` where |residual| exceeds the tolerance (``tol_m`` m for x, y, z,
    ``tol_rad`` rad for rx, ry, rz) somewhere, or the user's tolerance spec ``spec`` (6,)
    SI where that is larger.
    """
    dofs = []
    spec = np.zeros(6) if spec is None else np.asarray(spec, float)
    for j, d in enumerate(POSE_DOFS):
        tol = max(tol_m if j < 3 else tol_rad, float(spec[j]))
        r = residual[:, j]
        bad = np.abs(r) > tol
        intervals = []
        for s, e in zip(*run_bounds(bad)):
            seg = r[s:e + 1]
            intervals.append((float(t[s]), float(t[e]), float(seg[np.argmax(np.abs(seg))])))
        dofs.append(DofResidual(
            dof=d, rms=float(np.sqrt(np.mean(r ** 2))),
            max=float(np.max(np.abs(r))) if r.size else 0.0,
            partial=bool(np.any(bad)), intervals=tuple(intervals)))
    return ResidualStats(tuple(dofs))


def check_plan_arguments(base, reference, options, source) -> None:
    """:func:`~.attempts.plan_motion`'s argument types, and the base and the reference on
    one knot grid (StewartInputError naming the argument)."""
    from ..errors import input_error
    from .options import PlannerOptions
    if not isinstance(reference, Reference):
        raise input_error(f"expected a Reference (hold_reference or path_reference), got "
                          f"{type(reference).__name__}", source, key="reference")
    if options is not None and not isinstance(options, PlannerOptions):
        raise input_error(f"expected PlannerOptions or None, got {type(options).__name__}",
                          source, key="options")
    if not all(hasattr(base, a) for a in ("pose", "rate", "acc")):
        raise input_error("expected the base motion on the knot grid, with pose, rate and "
                          "acc (K, 6) (e.g. Sines(...).evaluate(t)), got "
                          f"{type(base).__name__}", source, key="base")
    bt = getattr(base, "t", None)
    if bt is not None:
        bt = np.asarray(bt, float)
        same = bt.shape == reference.t.shape and np.allclose(bt, reference.t, rtol=0,
                                                             atol=1e-9)
        if not same:
            span = (lambda t: f"{t.size} times {t[0]:g}..{t[-1]:g} s" if t.size else
                    "no times")
            raise input_error(f"the base's times ({span(bt.reshape(-1))}) are not the "
                              f"reference's knot times ({span(reference.t)}): expected "
                              "both on the same knot grid", source, key="base.t")
