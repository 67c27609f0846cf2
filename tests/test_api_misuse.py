"""Misuse of the Python API raises StewartInputError (or TypeError with
a clear message), never a bare AttributeError, LinAlgError or numpy ValueError."""
import numpy as np
import pytest

from stewart_plan import Kinematics, Platform
from stewart_plan.errors import StewartInputError

HOME = Platform.paper().home_pose()


@pytest.mark.parametrize("call,exc,match", [
    (lambda k: Kinematics("paper"), TypeError, "expected a Platform"),
    (lambda k: Kinematics(None), TypeError, "expected a Platform"),
    (lambda k: Kinematics(Platform.paper(), mode=5), StewartInputError, "mode"),
    (lambda k: k.inverse(None), StewartInputError, "upper.*None"),
    (lambda k: k.inverse(np.full(6, 1e200)), StewartInputError, "out of range"),
    (lambda k: k.legs(np.full(6, 1e200)), StewartInputError, "out of range"),
    (lambda k: k.inverse(HOME, upper_rate=np.full(6, 1e300)), StewartInputError, "upper_rate"),
    (lambda k: k.inverse(["a"] * 6), StewartInputError, "upper"),
    (lambda k: k.inverse("123456"), StewartInputError, "upper"),
    (lambda k: k.inverse(HOME + 1j), StewartInputError, "real"),
    (lambda k: k.inverse([]), StewartInputError, "upper"),
    (lambda k: k.forward(np.full(6, 0.5), tol=float("nan")), StewartInputError, "tol"),
    (lambda k: k.forward(np.full(6, 0.5), tol="x"), StewartInputError, "tol"),
    (lambda k: k.forward(np.full(6, 0.5), tol=-1), StewartInputError, "tol"),
    (lambda k: k.forward(np.full(6, 1e200)), StewartInputError, "length"),
    (lambda k: k.forward(np.full(6, 1e5)), StewartInputError, "length"),
    (lambda k: k.forward(None), StewartInputError, "length"),
    (lambda k: k.conditioning_of(None), StewartInputError, "jacobian_upper"),
    (lambda k: Platform.paper(anchors_upper=None), StewartInputError, "anchors_upper"),
    (lambda k: Platform.paper(anchors_upper="abcdef"), StewartInputError, "anchors_upper"),
    (lambda k: Platform.paper(radius_upper="x"), StewartInputError, "radius_upper"),
    (lambda k: Platform.paper(min_conditioning="x"), StewartInputError, "min_conditioning"),
    (lambda k: Platform.paper(name=3), StewartInputError, "name"),
    # found by the fuzz suite (tests/test_fuzz.py::test_fuzz_api_arguments)
    (lambda k: k.conditioning_of("abc"), StewartInputError, "jacobian_upper"),
    (lambda k: __import__("stewart_plan.motion", fromlist=["Sines"]).Sines(
        [("z", 0.01, 2.0)]).evaluate("abc"), StewartInputError, "t"),
])
def test_misuse_is_a_clear_error(kin, call, exc, match):
    with pytest.raises(exc, match=match) as e:
        call(kin)
    assert "\n" not in str(e.value)


# --------------------------------------------------------------------------- planning

def _sines(t):
    from stewart_plan import Sines
    return Sines([("z", 0.01, 4.0)]).evaluate(t)


T = np.arange(0.0, 0.5 + 1e-9, 0.01)


@pytest.mark.parametrize("call,match", [
    # a base sampled on other times than the reference's knots (the same count)
    (lambda k, pm, hr: pm(k, _sines(2 * T), hr(T, HOME)), r"base\.t.*same knot grid"),
    (lambda k, pm, hr: pm(k, _sines(T), hr(T[:-1], HOME)), r"base\.t.*51 times.*50 times"),
    (lambda k, pm, hr: pm(k, np.zeros((T.size, 6)), hr(T, HOME)), r"base: .*pose, rate and acc"),
    (lambda k, pm, hr: pm(k, _sines(T), HOME), r"reference: expected a Reference"),
    (lambda k, pm, hr: pm(k, _sines(T), hr(T, HOME), options={"dt": 0.01}),
     r"options: expected PlannerOptions"),
    (lambda k, pm, hr: hr(T, HOME[:5]), r"pose: expected a pose \(6,\)"),
    (lambda k, pm, hr: hr(T, "home"), r"pose: expected a pose"),
])
def test_planning_misuse_names_the_argument(kin, call, match):
    from stewart_plan import hold_reference, plan_motion
    with pytest.raises(StewartInputError, match=match):
        call(kin, plan_motion, hold_reference)


@pytest.mark.parametrize("seconds", [-1.0, 0.0, 0.015, float("nan")])
def test_a_horizon_shorter_than_two_knots_is_refused(seconds):
    from pathlib import Path

    from stewart_plan import load_problem
    path = (Path(__file__).resolve().parent.parent / "problems"
            / "paper_scenario1_moving_base.toml")
    problem = load_problem(path)
    with pytest.raises(StewartInputError, match=r"seconds: expected a duration of at least "
                                                r"two knots \(0\.02 s\)"):
        problem.with_duration(seconds)
    np.testing.assert_allclose(problem.with_duration(0.02).knot_times(), [0.0, 0.01, 0.02])


@pytest.mark.parametrize("options,match", [
    (dict(weights=(1, 2)), r"options\.weights: expected 6 weights"),
    (dict(weights=(1, 1, 1, 1, 1, -1)), r"options\.weights"),
    (dict(weights=(0,) * 6), r"options\.weights.*not all zero"),
    (dict(jerk_weight=-1.0), r"options\.jerk_weight: expected a value >= 0"),
    (dict(control_interval=-0.03), r"options\.control_interval"),
    (dict(buffer=float("nan")), r"options\.buffer: expected a finite number"),
    (dict(speed_margin=1.0), r"options\.speed_margin: expected a fraction in \[0, 1\)"),
    (dict(max_iter=0), r"options\.max_iter"),
    # a margin that leaves no stroke: exact inversion was taken as keeping every limit
    (dict(stroke_margin=0.075), r"options\.stroke_margin: a stroke of 0\.15 m leaves nothing"),
])
def test_planner_options_are_checked_as_a_problem_file_is(kin, options, match):
    from stewart_plan import PlannerOptions, hold_reference, plan_motion
    with pytest.raises(StewartInputError, match=match):
        plan_motion(kin, _sines(T), hold_reference(T, HOME), PlannerOptions(**options))


def test_an_unknown_phase_is_named():
    from stewart_plan import KnotStates, smooth
    p = Platform.paper()
    t = np.arange(0.0, 0.1 + 1e-9, 0.01)
    L = np.full((t.size, 6), p.min_length + p.stroke / 2)
    sp = smooth(p, KnotStates(t, L, np.zeros_like(L), np.zeros_like(L)), rate_hz=100)
    assert sp.phase_slice("compensation") == slice(int(np.argmax(sp.t >= 0)),
                                                   int(np.argmax(sp.t >= 0)) + t.size)
    with pytest.raises(StewartInputError, match=r"name: 'plan' is not a phase; expected one "
                                                r"of homing, compensation, parking"):
        sp.phase_slice("plan")
