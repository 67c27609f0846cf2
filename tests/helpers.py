"""Helpers shared by the test modules: independent checks and the problem texts several
files plan.  (Fixtures live in ``conftest.py``; ``fuzz_harness.py`` holds the fuzzers.)"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from stewart_plan.control.simulate import reference_on
from stewart_plan.geometry import Platform
from stewart_plan.kinematics import Kinematics
from stewart_plan.smoothing import KnotStates, smooth


def write(folder: Path, text: str, name: str = "problem.toml") -> Path:
    """Write ``text`` to ``folder / name`` and return that path."""
    path = Path(folder) / name
    path.write_text(text)
    return path


def z_sine_problem(duration_s: float = 2.0, formats=("csv", "npz")) -> str:
    """A problem text: a 10 mm heave sine of period 2 s over ``duration_s`` (0.5 s ramp),
    well inside every limit; ``formats`` the ``[export] formats`` list, or None for none."""
    text = f"""
[base]
kind = "sines"
duration_s = {duration_s}
ramp_s = 0.5
[[base.sines]]
dof = "z"
amplitude_mm = 10
period_s = 2.0
"""
    if formats is not None:
        text += "[export]\nformats = [" + ", ".join(f'"{f}"' for f in formats) + "]\n"
    return text


def check_every_limit(res, kin):
    """Independent of the controller's guard: the applied strokes at the setpoint rate
    against the platform's numbers, and the joints of the FK poses by the IK."""
    p = kin.platform
    sp = res.setpoints
    assert sp.stroke.min() >= -1e-9 and sp.stroke.max() <= p.stroke + 1e-9
    assert np.abs(sp.velocity).max() <= p.max_speed * (1 + 1e-9)
    assert np.abs(sp.acceleration).max() <= p.max_accel * (1 + 1e-9)
    jerk = np.diff(sp.acceleration, axis=0) / np.diff(sp.t)[:, None]
    assert np.abs(jerk).max() <= p.max_jerk * (1 + 1e-6)
    st = kin.legs(res.upper, res.base)
    assert np.abs(st.psi).max() <= p.psi_limit and np.abs(st.gamma).max() <= p.gamma_limit
    assert res.report()["feasible"]


def mid_stroke_setpoints(platform: Platform | None = None):
    """Smooth leg motions about mid-stroke (a few mm, well inside every limit): 0.5 s of
    knots every 10 ms, smoothed to 1 kHz setpoints of ``platform`` (default the paper's)."""
    P = platform or Platform.paper()
    t = np.arange(51) * 0.01
    w = 2 * np.pi * np.array([0.3, 0.5, 0.7, 0.4, 0.9, 0.2])
    c = np.array([2, 3, 4, 5, 1, 6]) * 1e-3
    arg = w * t[:, None]
    mid = P.min_length + 0.5 * P.stroke
    knots = KnotStates(t, mid + c * np.sin(arg), c * w * np.cos(arg), -c * w ** 2 * np.sin(arg))
    return smooth(P, knots, rate_hz=1000.0)


#: a problem for serve over loopback: the deck heaving 30 mm at 4 s, the AR controller
#: at 50 Hz (a test appends its own [controller] keys)
SERVE_PROBLEM = """
[problem]
name = "srv"
[base]
kind = "sines"
duration_s = 30.0
[[base.sines]]
dof = "z"
amplitude_mm = 30.0
period_s = 4.0
[controller]
rate_hz = 50
predictor = "ar"
"""


def start_serve(problem, sink_addr, *, rate_hz: float, duration: float, kin=None,
                ready_s: float = 30.0, **options):
    """``serve`` of ``problem`` in a thread on a loopback port of its own, its setpoints
    sent to ``sink_addr`` (``options``: serve's others, ``out``, ``mru_format``, and
    ``realtime``, the problem's ``[controller] realtime``, "off" unless given): (the
    thread, the MRU port, a dict whose ``"rep"`` is the report once the thread has
    ended)."""
    import threading
    from dataclasses import replace

    from stewart_plan.control.serve import serve
    ready, port, result = threading.Event(), {}, {}
    # the real-time set-up (its memory lock is the whole test process's) only where asked
    problem = replace(problem, controller=replace(problem.controller,
                                                  realtime=options.pop("realtime", "off")))

    def run():
        result["rep"] = serve(problem, ("127.0.0.1", 0), sink_addr, rate_hz=rate_hz,
                              timeout_s=0.5, duration=duration, quiet=True, kin=kin,
                              ready=lambda q: (port.setdefault("p", q), ready.set()),
                              **options)
    th = threading.Thread(target=run, daemon=True)
    th.start()
    assert ready.wait(ready_s)
    wait_for_serve_loop(th, ready_s, problem.controller.realtime)
    return th, port["p"], result


def wait_for_serve_loop(th, limit_s: float = 60.0, realtime: str = "off") -> None:
    """Until ``serve``, running in the thread ``th`` of this process, is past its set-up
    and in its loop: automatic collection off (``realtime_loop``) and, with its
    real-time set-up (``realtime`` not "off") on two cores or more, the thread on a core
    of its own (the set-up's last step).  The set-up after ``ready`` (a full collection
    of the test process's heap, the memory lock) took 1-3 s on a loaded machine, and a
    datagram that waits 1 s or more in the socket is stamped when it is read, not when
    it arrived (``mru_input.receive``'s guard against a stepped wall clock): the MRU
    clock would start late and the next samples look implausibly early.  A test of
    what serve makes of its samples starts its stream here."""
    import gc
    import os
    import time

    def in_loop():
        if gc.isenabled():
            return False
        if realtime == "off" or len(os.sched_getaffinity(0)) < 2:
            return True
        return len(os.sched_getaffinity(th.native_id)) == 1
    t_end = time.monotonic() + limit_s
    while not in_loop():
        assert th.is_alive(), "serve ended before its loop"
        assert time.monotonic() < t_end, f"serve not in its loop {limit_s} s after ready"
        time.sleep(0.001)


def send_mru_csv(problem, port: int, seconds: float, period_s: float = 0.02):
    """CSV datagrams of ``problem``'s base motion to the loopback ``port``, one every
    ``period_s`` s of wall time for ``seconds`` s: (the start, the first send), monotonic
    seconds."""
    import socket
    import time
    mru = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    t0 = time.monotonic()
    first_sent, k = None, 0
    while time.monotonic() - t0 < seconds:
        tm = period_s * k
        q = problem.base.evaluate(np.array([tm])).pose[0]
        msg = f"{tm:.4f}," + ",".join(f"{x:.6f}" for x in
                                       np.concatenate([q[:3], np.degrees(q[3:])]))
        mru.sendto(msg.encode(), ("127.0.0.1", port))
        if first_sent is None:
            first_sent = time.monotonic()
        k += 1
        time.sleep(max(0.0, t0 + period_s * k - time.monotonic()))
    mru.close()
    return t0, first_sent


def random_knot_states(kin, rng, n):
    """n upper/base knot state pairs near home (pose, rate, acc: (n, 18) each), SI."""
    home = kin.platform.home_pose()
    scale = np.array([0.02, 0.02, 0.02, 0.05, 0.05, 0.05])
    qU = home + scale * rng.uniform(-1, 1, (n, 6))
    qB = scale * rng.uniform(-1, 1, (n, 6))
    rU, rB, aU, aB = (scale * rng.uniform(-1, 1, (n, 6)) for _ in range(4))
    return np.hstack([qU, rU, aU]), np.hstack([qB, rB, aB])


def exact_hold_forces(pr) -> np.ndarray:
    """(N, 6) the leg forces exact inversion of the hold needs on the knot grid (N)."""
    t = np.arange(0.0, pr.duration, 0.01)
    ref = reference_on(pr, t).centre()
    b = pr.base.evaluate(t)
    return np.asarray(pr.dynamics().leg_forces(ref.pose, b.pose, ref.rate, b.rate,
                                               ref.acc, b.acc))


def applied_forces(pr, res):
    """(t, F (N, 6)) of the applied setpoints: the upper poses by the forward kinematics
    of the setpoint lengths on the true base, their rates and accelerations by central
    differences at the setpoint rate, and the inverse dynamics there."""
    sp = res.setpoints
    t = sp.t
    b = pr.base.evaluate(t)
    up = np.asarray(Kinematics(pr.platform).forward(sp.stroke + pr.platform.min_length,
                                                    b.pose))
    h = t[1] - t[0]
    rate = np.gradient(up, h, axis=0)
    acc = np.gradient(rate, h, axis=0)
    return t, np.asarray(pr.dynamics().leg_forces(up, b.pose, rate, b.rate, acc, b.acc))


#: 40 kg on the paper platform on a 1:10 model-scale sea, held still (its legs push
#: 64-77 N): ``{push}`` a ``max_push_force_N`` line or nothing, ``{T}`` the duration (s),
#: ``{controller}`` a ``[controller]`` table or nothing
PAYLOAD_SEA_PROBLEM = """
[platform]
preset = "paper"
{push}
[payload]
mass_kg = 40.0
com_m = [0.0, 0.0, 0.05]
inertia_kg_m2 = [0.65, 0.65, 1.25, 0.0, 0.0, 0.0]
[base]
kind = "sea_state"
hs_m = 0.4
tp_s = 10.0
gamma = 3.3
heading_deg = 135.0
scale = 10.0
seed = 11
duration_s = {T!r}
[reference]
kind = "hold"
[planner]
dt_s = 0.01
[smoothing]
rate_hz = 1000
{controller}"""


def payload_sea_problem(push: float | None, duration_s: float, controller: str = ""):
    """:data:`PAYLOAD_SEA_PROBLEM` parsed, with the push limit ``push`` N (None: none)."""
    import tomllib

    from stewart_plan.problem import parse_problem
    line = "" if push is None else f"max_push_force_N = {float(push)!r}"
    text = PAYLOAD_SEA_PROBLEM.format(push=line, T=float(duration_s), controller=controller)
    return parse_problem(tomllib.loads(text), "forces.toml")


def spy_window_solves(monkeypatch):
    """Record each window's coarse solves (their :class:`~stewart_plan.planner.stats.CoarseSolve`)
    and the status strings of the SQPs on every knot, in order, while a plan runs."""
    from stewart_plan.planner import fallback, windows
    coarse, fine = [], []
    real_coarse, real_sqp = windows.coarse_solve, fallback.solve_sqp

    def spy_coarse(*args, **kw):
        out = real_coarse(*args, **kw)
        coarse.append(out[1])
        return out

    def spy_sqp(*args, **kw):
        x, info = real_sqp(*args, **kw)
        fine.append(info.status.value)
        return x, info
    monkeypatch.setattr(windows, "coarse_solve", spy_coarse)
    monkeypatch.setattr(fallback, "solve_sqp", spy_sqp)
    return coarse, fine
