"""The initial state of a plan, and the plan of last resort: riding the base at home.

:func:`ride_states` (every leg at mid-stroke, at rest) keeps every limit whatever the
base does: it is the ``"home"`` initial state, the seed of the initial guess and the
answer when no solver finds a limit-keeping plan.  :func:`resolve_initial` turns the
``initial`` option (``"auto"``, ``"reference"``, ``"home"`` or a state) into a fixed start
or a free one, and :func:`start_violation` says why a start breaks a limit.
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from ..errors import input_error
from ..kinematics import Kinematics, home_on_base
from ..stopping import stop_extremes
from .reference import Reference
from .rows import Y_POSE, knot_model
from .stats import InitialState
from .transcription import stack_base

__all__ = ["INITIAL_MODES", "ride_states", "start_violation", "start_unstoppable",
           "resolve_initial", "base_window"]

INITIAL_MODES = ("auto", "reference", "home")


def base_window(base, sl: slice) -> SimpleNamespace:
    """The knots ``sl`` of a base motion (``pose``, ``rate``, ``acc`` (K, 6))."""
    return SimpleNamespace(pose=np.asarray(base.pose)[sl], rate=np.asarray(base.rate)[sl],
                           acc=np.asarray(base.acc)[sl])


def ride_states(kin: Kinematics, base) -> np.ndarray:
    """(K, 18) upper states (pose, rate, acc, SI) with every leg at mid-stroke and at rest:
    the platform riding the base at its home pose.

    Always within every limit (legs still at mid-stroke), so it is the plan of last
    resort, the ``"home"`` initial state and the seed of the planner's initial guess.
    Rates and accelerations follow from the exact Jacobians: l' = J_U q_U' + J_B q_B' = 0
    and l'' = J_U q_U'' + (terms in the rates) + J_B q_B'' = 0.
    """
    qB = np.asarray(base.pose, float)
    rB, aB = np.asarray(base.rate, float), np.asarray(base.acc, float)
    qU = home_on_base(kin.platform.home_pose(), qB)
    st = kin.inverse(qU, qB)
    JU, JB = st.jacobian_upper, st.jacobian_lower
    rU = -np.linalg.solve(JU, np.einsum("kij,kj->ki", JB, rB)[..., None])[..., 0]
    z = np.zeros_like(qU)
    st2 = kin.inverse(qU, qB, rU, rB, z, z)     # acceleration = the rate terms only
    aU = -np.linalg.solve(JU, (st2.acceleration + np.einsum("kij,kj->ki", JB, aB))[..., None])[..., 0]
    return np.hstack([qU, rU, aU])


def start_violation(kin: Kinematics, base0, y0: np.ndarray,
                    opts=None) -> tuple[str, str] | None:
    """Why the upper state ``y0`` (18,) over the base state ``base0`` (pose, rate, acc at
    one instant) breaks a limit, or cannot be reached from rest within the limits (the
    homing move plays the legs' fastest stop from it backwards, :mod:`.stop_rows`):
    (the reason in file units, the platform keys that set that limit), or None when it
    keeps every limit.  ``opts`` (:class:`~.options.PlannerOptions`): the force and
    power limits count too, with its payload and gravity (:mod:`.force_rows`)."""
    model = knot_model(kin.platform, forces=False) if opts is None else \
        knot_model(kin.platform, opts.payload, opts.gravity)
    p = kin.platform
    g, J = model(y0[None, :], stack_base(base0)[:1])
    if not np.all(np.isfinite(g)):
        return "the kinematics are not defined there (NaN)", ""
    lo, hi = model.true_bounds()
    g = g[0]
    cond = float(kin.conditioning_of(J[:, model.rows["length"].cols, Y_POSE])[0])
    if cond < p.min_conditioning:
        return (f"conditioning {cond:.4g} < min_conditioning {p.min_conditioning:g} "
                f"(too close to a singularity)", model.rows["singularity"].limit_keys)
    for c in range(lo.size):
        if g[c] < lo[c] - 1e-12 or g[c] > hi[c] + 1e-12:
            name, (v, a, z), unit = model.rows.in_file_units(c, (g[c], lo[c], hi[c]),
                                                             p.min_length)
            return (f"{name} {v:.4g} {unit} outside [{a:.4g}, {z:.4g}] {unit}",
                    model.rows.block_of(c).limit_keys)
    rows = model.rows
    L, V, A = (g[rows[n].cols] for n in ("length", "speed", "accel"))
    st = stop_extremes(-V, A, p.max_accel, p.max_jerk)       # reversed time
    for i in range(6):
        reach = (L[i] + st.down[i] - p.min_length, L[i] + st.up[i] - p.min_length)
        if reach[0] < -1e-12 or reach[1] > p.stroke + 1e-12:
            return (f"leg {i + 1} cannot reach its stroke {(L[i] - p.min_length) * 1e3:.4g} mm "
                    f"and speed {V[i] * 1e3:.4g} mm/s from rest within the stroke (it would "
                    f"pass {reach[0] * 1e3 if reach[0] < 0 else reach[1] * 1e3:.4g} mm)",
                    rows["length"].limit_keys)
        if abs(st.turn[i]) > p.max_speed * (1 + 1e-12):
            return (f"leg {i + 1} cannot reach its speed {V[i] * 1e3:.4g} mm/s and "
                    f"acceleration {A[i] * 1e3:.4g} mm/s^2 from rest within the speed limit "
                    f"(it would pass {abs(st.turn[i]) * 1e3:.4g} mm/s)",
                    rows["speed"].limit_keys)
    return None


def start_unstoppable(kin: Kinematics, base0, y0: np.ndarray) -> str | None:
    """Why no plan from the upper state ``y0`` (18,) over the base state ``base0`` keeps
    the stroke or the speed limit, in file units; None when every leg can stop within
    them.  Braking as hard as the limits allow is the stop that travels least
    (:func:`stewart_plan.stopping.stop_extremes`), so a leg whose fastest stop leaves
    the stroke, or passes the speed limit on the way, cannot be kept within them by any
    plan."""
    p = kin.platform
    b = stack_base(base0)[0]
    st = kin.inverse(y0[None, 0:6], b[None, 0:6], y0[None, 6:12], b[None, 6:12],
                     y0[None, 12:18], b[None, 12:18])
    l, v, a = st.length[0], st.velocity[0], st.acceleration[0]
    stop = stop_extremes(v, a, p.max_accel, p.max_jerk)
    hi_end = l + stop.up - p.min_length
    lo_end = l + stop.down - p.min_length
    top = np.abs(stop.turn)
    for i in range(6):
        out = hi_end[i] - p.stroke if hi_end[i] > p.stroke else max(-lo_end[i], 0.0)
        if out > 1e-9 or top[i] > p.max_speed * (1 + 1e-9):
            what = (f"stops {out * 1e3:.3g} mm beyond the stroke" if out > 1e-9 else
                    f"reaches {top[i] * 1e3:.4g} mm/s on the way")
            return (f"leg {i + 1} at {(l[i] - p.min_length) * 1e3:.4g} mm, moving at "
                    f"{v[i] * 1e3:.4g} mm/s and {a[i] * 1e3:.4g} mm/s^2, {what} at the "
                    f"fastest stop")
    return None


def resolve_initial(kin: Kinematics, base, reference: Reference, initial, source,
                    opts=None):
    """(upper state (18,) at t0, or None for a free start; how it was chosen,
    :class:`.stats.InitialState`).  ``opts``: the reference's start must keep the force
    and power limits too, with its payload and gravity."""
    y_ref0 = reference.state(0)
    b0 = base_window(base, slice(0, 1))
    t0 = float(reference.t[0])
    if initial is None:
        initial = "auto"
    if not isinstance(initial, str):
        y0 = np.asarray(initial, float).reshape(18)
        broken = start_violation(kin, b0, y0)
        if broken is not None:
            raise input_error(f"the given initial state at t = {t0:g} s breaks a limit: "
                              f"{broken[0]}", source, key="initial")
        return y0, InitialState(mode="given", used="given", reason="given by the caller")
    if initial not in INITIAL_MODES:
        raise input_error(f"expected one of {', '.join(INITIAL_MODES)}, got {initial!r}",
                          source, key="[planner] initial")
    if initial == "home":
        y0 = ride_states(kin, b0)[0]
        return y0, InitialState(mode="home", used="home",
                                reason="legs at mid-stroke and at rest, riding the base")
    broken = start_violation(kin, b0, y_ref0, opts)
    if broken is None:
        why = start_unstoppable(kin, b0, y_ref0)
        if why is not None and initial == "reference":
            raise input_error(
                f"the initial state (the reference's at t = {t0:g} s) cannot be held within "
                f"the limits: {why} (use [planner] initial = \"auto\" to let the planner "
                f"choose the start, or \"home\")", source,
                key="[base]/[reference] ([platform] stroke_mm, max_speed_mm_s, "
                    "max_accel_mm_s2, max_jerk_mm_s3)")
        if why is None:
            return y_ref0, InitialState(
                mode=initial, used="reference",
                reason="the reference's own state at t = 0 keeps every limit")
        # keeps every limit at t0, but is on its way out of them: no plan from it can
        # keep them (the solvers would spend their iterations on it, and the plan ride
        # the base at home)
        return None, InitialState(
            mode="auto", used="optimized",
            reason=f"the reference's state at t = {t0:g} s cannot be held within the "
                   f"limits ({why}); the planner chose the start")
    why, keys = broken
    if initial == "reference":
        # the start is the reference's own state over the base: the keys the user typed
        # that put it out of reach are the base motion, the reference and the limit
        raise input_error(
            f"the initial state (the reference's at t = {t0:g} s) is out of reach: {why}; "
            f"the base motion or the reference at the start is outside the workspace (use "
            f"[planner] initial = \"auto\" to let the planner choose the start, or "
            f"\"home\")", source, key="[base]/[reference]" + (f" ({keys})" if keys else ""))
    return None, InitialState(mode="auto", used="optimized",
                              reason=f"the reference's state at t = {t0:g} s is out of "
                                     f"reach ({why}); the planner chose the start")
