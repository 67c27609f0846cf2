"""The fallback chains: a :class:`Strategy` is one step (a solver, or a candidate
answer), a chain the ordered tuple of them, tried until one ends it.

:data:`WINDOW_CHAIN` is a window's: the SQP, IPOPT, the known-future MPC, the best
limit-keeping candidate.  The plan's attempts around it (:data:`.attempts.PLAN_CHAIN`:
coarse control intervals, then one control point per knot; riding the base at home when
none gives an answer) are in :mod:`.attempts`.  Each solver that fails adds ``"name: why"`` to the failures and
``(name, status)`` to :attr:`SolverStats.fallbacks`, in the chain's order.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Callable

import numpy as np

from .. import bandqp
from .ipopt import ipopt_rounds
from .sqp import BestIterate, solve_sqp, violation_mask
from .stats import SolverStats
from .transcription import Transcription

__all__ = ["Strategy", "run_chain", "WindowRun", "WINDOW_CHAIN"]


@dataclass(frozen=True)
class Strategy:
    """One step of a fallback chain: ``name`` as the report names it, ``applies(run)``
    whether it is tried given what the chain did so far, and ``run(run)`` that tries it:
    True when the chain ends with it (its answer is the run's)."""

    name: str
    applies: Callable[[Any], bool]
    run: Callable[[Any], bool]


def run_chain(chain: tuple[Strategy, ...], state) -> None:
    """Try the strategies of ``chain`` that apply, in order, until one ends it."""
    for strategy in chain:
        if strategy.applies(state):
            state.tried.append(strategy.name)
            if strategy.run(state):
                return


@dataclass
class WindowRun:
    """The state of one window's solver chain (:data:`WINDOW_CHAIN`)."""

    prob: Transcription
    half: Transcription
    best: BestIterate
    g0: np.ndarray
    x: np.ndarray
    sel_k: np.ndarray
    sel_j: np.ndarray
    level: float
    stats: SolverStats
    known_future: Callable | None
    #: a callable returning another start (x, sel_k, sel_j): riding the base at home over
    #: a receding window's new stretch (:func:`.windows.plan_window`), or None
    restart: Callable | None = None
    #: how failures and fallbacks name the second start's SQP
    restart_name: str = "sqp from riding the base"
    failures: list = field(default_factory=list)
    tried: list = field(default_factory=list)
    answer: tuple | None = None     # (control points (ncp, 6) or None, statistics)


def _sqp(r: WindowRun) -> bool:
    """The SQP on the banded QP; on failure its effort counts in the window's."""
    opts = r.prob.opts
    x_sqp, info = solve_sqp(r.prob, r.half, r.x, r.sel_k, r.sel_j, r.level, r.best,
                            max_sqp=opts.max_iter, settings=opts.sqp)
    if info.success:
        r.answer = r.prob.control_points(x_sqp), replace(info, windows=r.stats.windows)
        return True
    r.failures.append(f"sqp: {info.text}")
    r.stats = replace(r.stats.failed("sqp", info.status), iterations=info.iterations,
                      solve_time_s=info.solve_time_s, qp_iterations=info.qp_iterations)
    return False


def _sqp_restart(r: WindowRun) -> bool:
    """The SQP again (after the coarse solve, as the first) from riding the base at home
    over the window's new stretch, where the first started from the previous window's
    share of that ride: a mix of the reference's and the ride's poses can lie where no
    linearisation of the singularity guard or the joint angles leads out, while riding
    keeps every limit.  Both SQPs' effort counts."""
    x, sel_k, sel_j, guess_x, coarse = r.restart()
    if guess_x is not None:
        r.best.offer(guess_x, "initial guess")
    r.best.offer(x, "initial guess" if guess_x is None else "coarse plan")
    first = r.stats
    opts = r.prob.opts
    x_sqp, info = solve_sqp(r.prob, r.half, x, sel_k, sel_j, r.level, r.best,
                            max_sqp=opts.max_iter, settings=opts.sqp)
    extra = [first] + ([coarse] if coarse is not None else [])
    info = replace(info, iterations=info.iterations + sum(e.iterations for e in extra),
                   solve_time_s=info.solve_time_s + sum(e.solve_time_s or 0.0 for e in extra),
                   qp_iterations=(info.qp_iterations or 0) + sum(e.qp_iterations or 0
                                                                 for e in extra))
    if info.success:
        r.answer = r.prob.control_points(x_sqp), replace(info, windows=first.windows,
                                                         fallbacks=first.fallbacks)
        return True
    r.failures.append(f"{r.restart_name}: {info.text}")
    r.stats = replace(first.failed(r.restart_name, info.status),
                      iterations=info.iterations, solve_time_s=info.solve_time_s,
                      qp_iterations=info.qp_iterations)
    return False


def _ipopt(r: WindowRun) -> bool:
    """IPOPT (after the SQP on a short window: every row at once); both solvers'
    effort counts."""
    prob, opts = r.prob, r.prob.opts
    after_sqp = "sqp" in r.tried
    if after_sqp and prob.K <= opts.all_rows_below:
        r.level = -1.0
        r.sel_k, r.sel_j = violation_mask(prob, r.g0, r.level)
    x_ip, info = ipopt_rounds(prob, r.half, r.x, r.sel_k, r.sel_j, r.level, r.best)
    stats = r.stats
    stats = replace(stats, iterations=info.iterations + (stats.iterations if after_sqp else 0),
                    solve_time_s=info.solve_time_s + (stats.solve_time_s if after_sqp else 0),
                    setup_time_s=info.setup_time_s + (stats.setup_time_s if after_sqp else 0),
                    rows=info.rows, variables=info.variables, rounds=info.rounds)
    if info.success:
        r.stats = replace(stats, status=info.status, message=info.message, success=True,
                          feasible=True)
        r.answer = prob.control_points(x_ip), r.stats
        return True
    r.failures.append(f"ipopt: {info.text}")
    r.stats = stats.failed("ipopt", info.status)
    return False


def _known_future(r: WindowRun) -> bool:
    """The receding-horizon MPC through the window with its known future
    (:func:`.known_future.mpc_through_window`): a candidate answer, verified on every
    knot by the best iterate."""
    d, info = r.known_future()
    r.stats = replace(r.stats, solve_time_s=r.stats.solve_time_s + info["time_s"])
    if d is None:
        r.failures.append(f"known-future MPC: a QP failed after {info['ticks']} ticks")
    elif not r.best.offer_points(d, "known-future MPC") and r.best.d is None:
        r.failures.append("known-future MPC: its plan breaks a limit")
    return False


def _best_iterate(r: WindowRun) -> bool:
    """The lowest-cost limit-keeping candidate seen (the solvers' iterates, the initial
    guess, the coarse plan, the known-future MPC's plan), or none."""
    r.answer = r.best.answer(r.stats, r.failures)
    return True


#: a window's solvers in order (:func:`.windows.run_solvers`): the SQP (``solver = "sqp"`` with
#: the banded QP; on a receding window that starts from the previous window's plan, again
#: from riding the base), IPOPT (the solver, or the SQP's fallback), the known-future MPC (the
#: last attempt's windows), then the best limit-keeping candidate; a window with none
#: has no answer and the plan rides the base (:data:`.attempts.PLAN_CHAIN`)
WINDOW_CHAIN = (
    Strategy("sqp", lambda r: r.prob.opts.solver == "sqp" and bandqp.available(), _sqp),
    Strategy("sqp from riding the base", lambda r: "sqp" in r.tried and r.restart is not None,
             _sqp_restart),
    Strategy("ipopt", lambda r: not r.tried or r.prob.opts.ipopt_fallback, _ipopt),
    Strategy("known-future MPC", lambda r: r.known_future is not None, _known_future),
    Strategy("best iterate", lambda r: True, _best_iterate),
)
