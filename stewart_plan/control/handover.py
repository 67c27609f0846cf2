"""The MPC's hand-over between the fast loop and the MPC's process as flat float64
buffers: a job's arguments one way, its :class:`~.mpc_worker.Plan` the other.

Pickling a plan (a dataclass of eight arrays) and unpickling it took 0.2 ms inside a
fast period, a job's arguments 0.15 ms; packed, each is one buffer and a few array
views, about 20 us.  Every number travels as a float64, so what arrives is what was
sent, bit for bit.  What does not fit the layout (a new predictor, a reason, other
counts, arrays of another type) travels pickled, as before (:func:`job_bytes` and
:func:`plan_bytes` return None for it).
"""
from __future__ import annotations

import numpy as np

from .legs import LegState
from .mpc_worker import Plan

__all__ = ["HANDOVER", "job_bytes", "job_from_bytes", "plan_bytes", "plan_from_bytes"]

_JOB, _PLAN = b"SPJ1", b"SPP1"      # (a pickle starts with b"\x80")
#: the plan's scalars, in order, before its arrays
_PLAN_HEAD = ("start", "dt", "base_dt", "ok", "mpc_s", "predict_s", "total_s",
              "headroom", "has_headroom", "planned", "n_dev", "n_base", "qp_fail",
              "reanchor")


def _f64(*arrays) -> bool:
    return all(isinstance(a, np.ndarray) and a.dtype == np.float64 for a in arrays)


def job_bytes(t, samples, legs, reanchor, predictor, now=False) -> bytes | None:
    """A job's arguments (MPC tick t s, samples (n, 7) rows (t, pose), the applied
    :class:`~.legs.LegState`, re-anchor, predictor, now) as bytes; None when they do
    not fit (a predictor to hand over, other types)."""
    if predictor is not None or not isinstance(legs, LegState) or \
            not _f64(samples, legs.length, legs.velocity, legs.acceleration) or \
            samples.ndim != 2 or samples.shape[1] != 7:
        return None
    head = np.array([float(t), float(bool(reanchor)), float(bool(now)), samples.shape[0]])
    return _JOB + b"".join(np.ascontiguousarray(a).tobytes() for a in
                           (head, legs.length, legs.velocity, legs.acceleration, samples))


def job_from_bytes(data: bytes) -> tuple:
    """The arguments :func:`job_bytes` packed."""
    a = np.frombuffer(data, np.float64, offset=len(_JOB))
    t, reanchor, now, n = a[:4]
    legs = LegState(a[4:10].copy(), a[10:16].copy(), a[16:22].copy())
    samples = a[22:22 + 7 * int(n)].reshape(-1, 7).copy()
    return float(t), samples, legs, bool(reanchor), None, bool(now)


def plan_bytes(plan) -> bytes | None:
    """A :class:`~.mpc_worker.Plan` as bytes; None when it does not fit (a reason, counts
    other than ``qp_fail`` and ``reanchor``, arrays other than float64 of the plan's
    shapes)."""
    if type(plan) is not Plan or plan.reason or plan.counts is None or \
            set(plan.counts) != {"qp_fail", "reanchor"}:
        return None
    base = (plan.base_pose, plan.base_rate, plan.base_acc)
    planned = tuple(plan.planned_base) if plan.planned_base is not None else ()
    if not _f64(plan.dev, *base, *planned) or plan.dev.ndim != 2 or \
            plan.dev.shape[1] != 18 or len(planned) not in (0, 3) or \
            any(a.shape != (base[0].shape[0], 6) for a in base + planned):
        return None
    head = np.array([plan.start, plan.dt, plan.base_dt, float(bool(plan.ok)), plan.mpc_s,
                     plan.predict_s, plan.total_s,
                     0.0 if plan.headroom is None else plan.headroom,
                     float(plan.headroom is not None), float(bool(planned)),
                     plan.dev.shape[0], base[0].shape[0], plan.counts["qp_fail"],
                     plan.counts["reanchor"]], dtype=np.float64)
    return _PLAN + b"".join(np.ascontiguousarray(a).tobytes()
                            for a in (head, plan.dev) + base + planned)


def plan_from_bytes(data: bytes) -> Plan:
    """The plan :func:`plan_bytes` packed (its arrays read-only views of ``data``)."""
    a = np.frombuffer(data, np.float64, offset=len(_PLAN))
    h = dict(zip(_PLAN_HEAD, a[:len(_PLAN_HEAD)].tolist()))
    n_dev, n_base = int(h["n_dev"]), int(h["n_base"])
    i = len(_PLAN_HEAD)
    dev = a[i:i + 18 * n_dev].reshape(n_dev, 18)
    i += 18 * n_dev
    arrs = []
    for _ in range(6 if h["planned"] else 3):
        arrs.append(a[i:i + 6 * n_base].reshape(n_base, 6))
        i += 6 * n_base
    return Plan(h["start"], h["dt"], dev, h["base_dt"], arrs[0], arrs[1], arrs[2],
                bool(h["ok"]), planned_base=tuple(arrs[3:]) if h["planned"] else None,
                mpc_s=h["mpc_s"], predict_s=h["predict_s"], total_s=h["total_s"],
                reason="", counts={"qp_fail": int(h["qp_fail"]),
                                   "reanchor": int(h["reanchor"])},
                headroom=h["headroom"] if h["has_headroom"] else None)


#: the codec of :class:`~.mpc_worker.MPCWorker` (``codec=``) for the controller's jobs
HANDOVER = (job_bytes, job_from_bytes, plan_bytes, plan_from_bytes)
