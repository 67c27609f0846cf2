"""The solvers' settings: :class:`SQPSettings` (the SQP, its coarse start and its initial
guess) and :class:`KnownFutureSettings` (the known-future MPC of last resort), reached
through :attr:`PlannerOptions.sqp <stewart_plan.planner.options.PlannerOptions>` and
:attr:`PlannerOptions.known_future`.

Like the solver options of IPOPT or acados, they tune how the planner searches, not the
problem it solves: the limits, margins and cost stay the problem file's.  Every default
is the value the corpus measurements chose (the reason is given with each field); a
change moves the plans, so the problem files do not expose them.

Normalised row values: 0 is the middle of a row's range, 1 its margin's bound
(:meth:`.transcription.Transcription.all_row_values`); "a half range" is the distance
from the middle to that bound.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

__all__ = ["SQPSettings", "KnownFutureSettings"]


@dataclass(frozen=True)
class SQPSettings:
    """The Gauss-Newton SQP's settings (:func:`.sqp.solve_sqp`), its coarse start
    (:mod:`.coarse`) and the initial guess it starts from (:mod:`.windows`).

    Elastic QP rows and their penalty
        ``elastic_min``: smallest l1 penalty of the elastic QP rows, per unit of normalised
        violation (1e5).  The penalty follows the multipliers (10x the largest seen);
        1e5 lies far above them on every corpus case, and a much larger one makes the
        interior point's Newton systems lose their digits.

        ``penalty_strikes``: tenfold penalty raises in a row that have not halved how far
        the rows give way, after which the penalty is not raised until they do (2).
        Rows that give way at a linearisation without a limit-keeping point do so by the
        same amount at every penalty; counting them ran the penalty up tenfold per
        iteration, to 1e10 in five, where the QP stops at its iteration limit (and the
        held rows beside them, whose multipliers sit at the penalty too, to 5e13).

        ``held``: how far (in the rows' scales) a row may give way and still count as
        held (1e-9, below the QPs' tightest tolerance of 1e-8).

    Step screening
        ``max_screens``: QP solves at one point that add the rows the full step would
        break (6): the cap keeps a point whose every step finds new rows from
        spending its QPs there; the line search handles what is left.

        ``local_max_new``, ``local_pad_s``, ``local_max_cols``: a screen's QP is solved
        around its new rows only when they are at most ``local_max_new`` of the rows
        (0.5) and, widened by ``local_pad_s`` s each side (1.0 s), cover at most
        ``local_max_cols`` of the columns (0.8).  The banded QP's solution moves little
        far from a change; these values cut 6 % of the QP work over the corpus (8 % on
        its worst case) with the plans within 0.11 mm and 0.3 deg; 0.5 s padding or 0.9
        of the columns cost accuracy against IPOPT's plan.

        ``local_warm_step``: with force rows, a screen's local QP starts from the last
        QP's multipliers when that QP's step (max-norm, in the control points' units)
        was below this (1e-2).  Force rows lie near their bounds wherever the static
        load dominates, so a small step's screen adds rows beside many held ones and the
        solution moves little: on the 2,000-knot benchmark with binding push and pull
        limits the solve on every knot's local QPs take 3-7 interior-point iterations
        (7-17 cold).  After a larger step (the coarse start's first, 2.4e-2) a warm
        local QP took 13-16 instead of 7-11.  Plans without force rows keep cold
        screens.

    Inexact SQP: the QPs' tolerance
        ``qp_tol_first``: the first QP's tolerance (1e-2: the first steps are large).

        ``qp_tol_schedule``: ((step above, tolerance), ...), the first entry whose step
        (max-norm of the accepted step, in the control points' units) is exceeded gives
        the next QP's tolerance: 1e-2 above 1e-2, 1e-4 above 1e-3, 1e-6 above 1e-4,
        1e-8 below.  Tight QPs pay only near the end, where the Gauss-Newton steps are
        small.

        ``qp_tol_retry``: the tolerance a QP that failed at a tighter one is solved again
        at, and the floor from then on (1e-4).  A QP whose rows give way can stall at
        1e-8 where the normal matrix loses its digits; at 1e-4 it converges in 19-31
        iterations.

        ``qp_max_iter``: interior-point iterations per QP (200).

        ``warm_step``: steps below which the next QP starts from the last one's
        multipliers when its rows are the same (0.1).  The warm start pays once the
        rows have settled: 8 % less QP work over 20 median and hard corpus cases than
        at 1e-2.

    Line search
        ``violation_slack``: the line search takes a step that breaks a limit by up to
        this fraction of its half range, never more than the current point does when
        that is more (0.02).  The SQP converges only at a point that keeps every limit;
        without slack every step of the hard cases was cut to a quarter, 0.02 takes
        2-4 % less QP work over 22 cases (0.05 alike).

        ``ls_refine``: bisections between an accepted step alpha < 1 and the refused
        2 alpha, for the longest acceptable step (3).  Each costs an evaluation, cheap
        against a QP: 7 % less QP work over 13 hard corpus cases, 18 % less solve time;
        1, 2, 4 or 6 alike or less.

        ``max_halvings``: halvings of the step before the line search fails (16: a step
        of 1.5e-5 of the QP's).

        ``soc_max_break``: the second-order correction is tried only when the refused
        full step breaks no limit by more than this fraction of a half range beyond the
        current point's worst violation (0.1).  Every correction tried beyond 0.1 on
        the hard corpus cases was refused; skipping them left the plans the same and cut
        6-9 % of the QP work on three of 16 cases.

    Row generation
        ``drop_below``: rows an accepted step leaves below this normalised value leave
        the selection (0.2; row generation brings them back should a later step come
        near).  13 % less QP work on 12 median corpus cases, 20 % on the 10 hardest
        (0.1-0.3 alike), the costs within 2e-5.

        ``grow_near``: a new row brings every row of its column within 0.1 s whose
        normalised value exceeds ``grow_near`` x the active threshold (0.0: all of them;
        those far inside leave again after the step).  Fewer screens: 7 % less QP work
        and 12 % less time on 12 median cases than at 0.5.

        ``band_near``, ``band_step``: the dead band's residuals join the QP beyond this
        fraction of their band at the point (0.5) and, screened like the limit rows,
        after a step (0.9); the others cost nothing while they stay inside it.

        ``prox_start``, ``coarse_prox_start``: the weight of the dead band's proximal
        term (on the banded residuals' change, in the QP's Hessian) at the start of the
        solve on every knot (1e-3) and of the coarse levels (1e-2).  It is raised 4x
        when the line search cuts a step, on every knot also when a taken step raises
        the cost, and halved after a full step (down to 1e-6).  The solve on every knot
        starts from the coarse plan, near the answer, where moving along the band is
        most of what is left; from 1e-2 each of its steps crept a few mm along the band
        while the weight fell by halves (the corpus's worst case: 21 iterations on
        every knot, the cost falling by 1.3e-3 of itself after the first step).  Over
        the corpus 0.94 of the QP work (the 109 plans that change: geometric mean 0.88;
        the worst case 0.67; the most 2.5x, on a small case), the objectives within
        -0.6 % and +0.5 % (median -1e-6), the same statuses and exit codes, the plans
        within 20 mm and 2.9 deg inside their bands.  The coarse levels at 1e-3 too:
        0.92, but two receding cases 1.3x, past 1 ms per knot; every knot at 1e-4:
        0.97 (a band with nothing to gain then wanders: 4.7x on one case); without the
        raise on a cost rise, steps swinging across a band ended 0.2-0.9 % higher; a
        floor of 1e-4 or 1e-5 instead of 1e-6 alike.  Plans without a dead band do not
        use it.

    Convergence and stopping
        ``flat_cost``: cost change per knot (mm^2 for unit weights) below which a
        limit-keeping SQP has converged (1e-7).

        ``flat_rel``: relative cost change below which a limit-keeping SQP has converged
        (1e-6).  12 % less QP work over the corpus than 1e-8, the plans within 0.08 mm
        and 0.08 deg; 1e-5 moved plans in flat valleys by 2.2 mm.

        ``stall``, ``stall_rel``: a limit-keeping SQP whose cost fell by less than
        ``stall_rel`` of itself (1e-4) over the last ``stall`` iterations (3) has
        converged: on a dead band's flat valleys, and along curved bounds held for
        seconds, the iterates crawl at no gain (the operability vessel's records took
        850 and 501 interior-point iterations instead of 1,889 and 1,145 at 1e-5, their
        time within spec the same to 0.1 %).  Where the limits bind for seconds the
        Gauss-Newton steps, blind to the bounds' curvature, each lower the cost by
        1e-5-1e-4 of itself: on the nine random corpus cases with a payload that took
        over 1 ms per knot, 3 iterations instead of 5 took 0.70-0.90 of the QP work
        (interior-point iterations times rows).  2 iterations took 0.44-0.85, but
        stopped on plateaus a later step leaves (one objective 1.2 % higher).

        ``stuck``, ``stuck_rel``, ``stuck_cost``: an SQP whose iterates break a limit by
        no less than (1 - ``stuck_rel``) (0.01) of what they did ``stuck`` (10) accepted
        iterations before, at a cost no more than ``stuck_cost`` (1e-3) of it lower,
        stops as infeasible: the linearisations do not lead out (otherwise all its
        iterations, of 0.1-3 s each, the cost creeping up).

    The coarse start (:mod:`.coarse`)
        ``coarse_flat_rel``: the coarse solve's convergence test, relative cost change
        (1e-4).  The solve on every knot converges from its plan to ``flat_rel``;
        1e-6 here took 8 % more QP work on four hard corpus cases, 1e-3 17 % more on
        the worst one.

        ``coarse_stall``, ``coarse_stall_rel``: the coarse solve has also converged,
        keeping every limit, once its cost fell by less than ``coarse_stall_rel`` of
        itself (2e-3) over the last ``coarse_stall`` iterations (3).  From a start far
        from the answer (riding the base at home under a roll beyond the envelope) the
        coarse iterates creep along the bounds they hold, each step lowering the cost
        by 4e-4-6e-4 of itself, which ``coarse_flat_rel`` never stops: 25 coarse
        iterations there, of which the last nine lowered the cost by 0.3 %.  Stopped
        after 19, the solve on every knot ends as well (the plan's objective the same
        to 3e-7) and the QP work is 0.90 of that; the coarse solves of the other slow
        corpus cases mostly stop as before.  The coarse rows only ever join: of that
        case's 22,000 coarse QP rows 2,500 have nonzero multipliers and 9,000 lie below
        half their range, but letting those with zero multipliers go below 0.15-0.5
        took 1.05x the QP work there (0.6-0.7x on one other case, 1.0x on a third):
        the next steps' screens brought most of them back, each with a whole QP.

        ``coarse_lost``: a coarse plan (not an easy one) that ends beyond a limit on
        its own knots by more than this (normalised, of a half range: 1e-3, 0.024 deg of
        a 24.25 deg joint limit) is lost: its start found no limit-keeping way, and the
        solve on every knot from it none either.  A receding window lost from the last
        window's plan starts again from riding the base before that solve
        (receding__log_level4_w5: 0.82 of its QP work), and under ``initial = "auto"``
        a fixed start lost there goes to a start the optimizer chooses at once
        (random__r098: 0.52); no plan of the corpus changes.

        ``coarse_probe``: a first coarse step taken whole that breaks no limit by more
        than this (normalised, of a half range) marks an easy problem, which goes on to
        every knot from there (0.1): a coarse solve would only add work there.

        ``fine_select``: the solve on every knot starts with the rows beyond this x the
        active threshold at the coarse plan (0.95): 0.73 of the QP work on 20 hard corpus
        cases against also taking the rows the initial guess breaks; 1.0 was worse,
        0.7-0.9 a little.

        ``coarse_select``: the coarse solve starts with the rows beyond this x the active
        threshold at its start (0.9): 0.92 of the QP work on 20 hard corpus cases
        (0.95: 0.96).

        ``force_select``: the force and power rows join the first selections of
        ``coarse_select`` and ``fine_select`` beyond this x the active threshold instead
        (0.99; the solve on every knot: ``fine_force_select``).  A force row's normalised
        value is its force over its limit, near 1 wherever the static load dominates:
        at 0.95 nearly every knot's six force rows joined (11,646 rows on the 2,000-knot
        benchmark with binding push and pull limits, 3,546 of them active at the end),
        and row generation brings in those a step comes near anyway.  0.72-0.89 of the
        QP work on that benchmark at 500-4,000 knots and 0.67-0.94 on four push-bound
        test problems (1.0 on a power-bound one), the costs within 1e-8; 0.98 and 1.0
        did worse than 0.99.

        ``fine_force_select``: the force and power rows the solve on every knot starts
        with, beyond this x the active threshold at the coarse plan (0.995).  The coarse
        plan lies near the answer and its screens are warm (``local_warm_step``), so
        fewer rows pay: on the binding benchmark 4,860 force rows at the end instead of
        8,058 (about 3,540 at their bounds).  Over that benchmark at 500-4,000 knots,
        three push-bound and one power-bound test problems and a receding horizon, with
        warm screens 0.77 of the QP work (interior-point iterations times rows) of 0.99
        with cold ones (0.56-0.93 on the benchmark, 1.06 and 1.22 on two small
        push-bound problems; warm screens alone 0.92), the costs within 1e-7; 0.993
        and 0.997 did worse (0.83, 0.79), and 0.995 for the coarse start too (its QP
        work 1.9x).

        ``coarser_min_knots``: the fewest knots of the coarser level (a free start's
        spline of twice the control interval) worth solving (12).

    The initial guess (:mod:`.windows`)
        ``mild``: exact inversion breaking no row by more than this (normalised) starts
        the SQP from itself; beyond it the start rides the base at home there (1.5, half
        a half range beyond the bound: riding keeps every limit, so the first QPs are
        feasible, but starts far from the reference; exact inversion that breaks the
        limits by less is the nearer start).

        ``join_s``: s over which an initial guess leaves a fixed start or the previous
        window's plan by a quintic (0.5 s: the acceleration's jump at a plain seam broke
        the jerk limits by up to 13x).

        ``share_min``: the least share of the ride guess a receding window's new stretch
        starts from (0.01: the previous window's plan may have taken none of it on a
        DOF, and the new stretch still starts from a little of the ride there).
    """

    elastic_min: float = 1e5
    penalty_strikes: int = 2
    held: float = 1e-9
    max_screens: int = 6
    local_max_new: float = 0.5
    local_pad_s: float = 1.0
    local_max_cols: float = 0.8
    local_warm_step: float = 1e-2
    qp_tol_first: float = 1e-2
    qp_tol_schedule: tuple[tuple[float, float], ...] = (
        (1e-2, 1e-2), (1e-3, 1e-4), (1e-4, 1e-6), (-math.inf, 1e-8))
    qp_tol_retry: float = 1e-4
    qp_max_iter: int = 200
    warm_step: float = 1e-1
    violation_slack: float = 0.02
    ls_refine: int = 3
    max_halvings: int = 16
    soc_max_break: float = 0.1
    drop_below: float = 0.2
    grow_near: float = 0.0
    band_near: float = 0.5
    band_step: float = 0.9
    prox_start: float = 1e-3
    coarse_prox_start: float = 1e-2
    flat_cost: float = 1e-7
    flat_rel: float = 1e-6
    stall: int = 3
    stall_rel: float = 1e-4
    stuck: int = 10
    stuck_rel: float = 0.01
    stuck_cost: float = 1e-3
    coarse_flat_rel: float = 1e-4
    coarse_lost: float = 1e-3
    coarse_probe: float = 0.1
    coarse_stall: int = 3
    coarse_stall_rel: float = 2e-3
    fine_select: float = 0.95
    coarse_select: float = 0.9
    force_select: float = 0.99
    fine_force_select: float = 0.995
    coarser_min_knots: int = 12
    mild: float = 1.5
    join_s: float = 0.5
    share_min: float = 0.01

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "qp_tol_schedule":
                if not v or v[-1][0] != -math.inf:
                    raise ValueError("SQPSettings.qp_tol_schedule: expected (step above, "
                                     "tolerance) pairs ending with (-inf, tolerance)")
            elif not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"SQPSettings.{f.name}: expected a finite number >= 0, "
                                 f"got {v!r}")


@dataclass(frozen=True)
class KnownFutureSettings:
    """The known-future MPC's settings (:func:`.known_future.mpc_through_window`), the
    last answer tried before riding the base at home.

    ``horizon_s``: s of known future each MPC tick plans (2.0 s: the causal
    controller's default window).

    ``control_s``: s per control interval of the MPC's own spline, rounded to whole
    ticks (0.2 s: 10 ticks of 20 ms; the causal controller's MPC has 0.1 s).

    ``sqp_iterations``: Gauss-Newton iterations per tick (2: with one, the
    linearisation at the last tick's solution let the acceleration pass its limit by
    45 %).

    ``max_rows``: rows each tick's QP holds at most (1500: every knot's, more than the
    causal controller's 350; without a real-time budget, rows left out let the plan run
    into states its QP had no solution from).

    ``shorter``: shorter horizons (each half the last) the MPC plans the window's end
    with, where its horizon would run past the known base motion (2).
    """

    horizon_s: float = 2.0
    control_s: float = 0.2
    sqp_iterations: int = 2
    max_rows: int = 1500
    shorter: int = 2

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"KnownFutureSettings.{f.name}: expected a finite number "
                                 f">= 0, got {v!r}")

