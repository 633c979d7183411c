"""Every bad input raises a Python exception with the Rust message (ValueError for bad values,
TypeError for wrong types, ibo.IboError for calls out of order), never a panic
(pyo3_runtime.PanicException derives from BaseException, so pytest.raises(Exception) would
not catch one and the test would fail) and never a crash of the interpreter. A refused call
changes nothing."""

import json
import math

import numpy as np
import pytest

import ibo

BOUNDS = [(0.0, 1.0), (-2.0, 2.0)]


def fresh(**options):
    opt = ibo.Optimizer(BOUNDS, seed=0, **options)
    for x in ([0.1, 0.2], [0.5, -1.0], [0.9, 1.5]):
        opt.tell(x, sum(x))
    return opt


@pytest.mark.parametrize(
    "x, y, error, message",
    [
        ([math.nan, 0.0], 1.0, ValueError, "not a finite number"),
        ([0.5, math.inf], 1.0, ValueError, "not a finite number"),
        ([0.5, 0.0], math.nan, ValueError, "not a finite number"),
        ([0.5, 0.0], math.inf, ValueError, "not a finite number"),
        ([0.5], 1.0, ValueError, "2 parameters"),
        ([0.5, 0.0, 1.0], 1.0, ValueError, "2 parameters"),
        ([1.5, 0.0], 1.0, ValueError, "outside its bounds"),
        ([0.5, -2.5], 1.0, ValueError, "outside its bounds"),
        ("0.5,0.0", 1.0, TypeError, "not a string"),
        ([[0.5, 0.0]], 1.0, TypeError, "sequence of numbers"),
        (np.zeros((1, 2)), 1.0, ValueError, "one-dimensional"),
        ([0.5, "a"], 1.0, TypeError, "sequence of numbers"),
        ({"x0": 0.5}, 1.0, TypeError, "sequence of numbers"),
        (None, 1.0, TypeError, "sequence of numbers"),
    ],
)
def test_tell_refuses_bad_points_and_values_and_changes_nothing(x, y, error, message):
    opt = fresh()
    before = opt.state()
    with pytest.raises(error, match=message):
        opt.tell(x, y)
    assert opt.state() == before


def test_tell_refuses_a_non_number_value():
    opt = fresh()
    with pytest.raises(TypeError):
        opt.tell([0.5, 0.0], "high")


@pytest.mark.parametrize(
    "bounds, options, error, message",
    [
        ([], {}, ValueError, "at least one parameter"),
        ([(1.0, 0.0)], {}, ValueError, "lower < upper"),
        ([(0.0, math.inf)], {}, ValueError, "finite"),
        ([(math.nan, 1.0)], {}, ValueError, "finite"),
        ([(-1e308, 1e308)], {}, ValueError, "finite width"),
        ([(0.0, 1.0)], {"kernel": "cosine"}, ValueError, "unknown kernel 'cosine'"),
        ([(0.0, 1.0)], {"acquisition": "qei"}, ValueError, "unknown acquisition"),
        ([(0.0, 1.0)], {"direction": "up"}, ValueError, "unknown direction"),
        ([(0.0, 1.0)], {"candidates": 0}, ValueError, "candidates"),
        ([(0.0, 1.0)], {"kappa": -1.0}, ValueError, "kappa"),
        ([(0.0, 1.0)], {"seed": -1}, OverflowError, "negative int"),
        ([(0.0, 1.0)], {"names": ["a", "b"]}, ValueError, "one name per parameter"),
        ([(0.0, 1.0), (0.0, 1.0)], {"names": ["a", "a"]}, ValueError, "appears twice"),
        ("0:1", {}, TypeError, "pairs"),
        ([(0.0,)], {}, TypeError, "pairs"),
    ],
)
def test_bad_settings_are_refused(bounds, options, error, message):
    with pytest.raises(error, match=message):
        ibo.Optimizer(bounds, **options)


@pytest.mark.parametrize(
    "state, message",
    [
        ("", "not a valid Optimizer state"),
        ("not json", "not a valid Optimizer state"),
        ("{}", "not a valid Optimizer state"),
        ("[1, 2, 3]", "not a valid Optimizer state"),
        ("\x00\xff", "not a valid Optimizer state"),
    ],
)
def test_corrupt_state_strings_are_refused(state, message):
    with pytest.raises(ValueError, match=message):
        ibo.Optimizer.from_state(state)


def test_every_truncation_and_a_damaged_field_of_a_state_are_refused():
    """No prefix of a valid state loads, and states damaged into inconsistent ones are
    refused on load rather than failing at the next ask."""
    opt = fresh()
    opt.ask()
    state = opt.state()
    for end in range(0, len(state), 37):
        with pytest.raises(ValueError):
            ibo.Optimizer.from_state(state[:end])
    document = json.loads(state)
    damaged = []
    for edit in (
        lambda s: s.__setitem__("design_shift", [0.5]),
        lambda s: s.__setitem__("fitted_at", 10**6),
        lambda s: s["observations"][0].__setitem__("x", [5.0, 0.0]),
        lambda s: s["observations"][0].__setitem__("y", None),
        lambda s: s["config"].__setitem__("space", []),
        lambda s: s["config"].__setitem__("kernel", "cosine"),
        lambda s: s.__setitem__("rng", "seed"),
    ):
        copy = json.loads(state)
        edit(copy)
        damaged.append(json.dumps(copy))
    for text in damaged:
        with pytest.raises(ValueError):
            ibo.Optimizer.from_state(text)
    assert ibo.Optimizer.from_state(json.dumps(document)).ask().shape == (2,)


def test_predict_before_any_observation_and_with_bad_points():
    with pytest.raises(ValueError, match="no observations"):
        ibo.Optimizer(BOUNDS).predict([[0.5, 0.0]])
    opt = fresh()
    with pytest.raises(ValueError, match="not a finite number"):
        opt.predict([[math.nan, 0.0]])
    with pytest.raises(ValueError, match="2 parameters"):
        opt.predict([[0.5]])
    with pytest.raises(TypeError):
        opt.predict(3.0)


def session(mode="shaping"):
    s = ibo.InteractiveSession(BOUNDS, mode=mode, metric=ibo.Metric.regular(2), seed=0)
    while True:
        step = s.next_step()
        if isinstance(step, ibo.Query):
            return s, step
        s.tell(float(step.x.sum()))


@pytest.mark.parametrize(
    "feedback, error, message",
    [
        (ibo.Shaping([0.5]), ValueError, "x_user"),
        (ibo.Shaping([0.5, 3.0]), ValueError, "outside"),
        (ibo.Shaping([math.nan, 0.0]), ValueError, "finite"),
        (ibo.Preference([True, False]), ValueError, "not accepted in this mode"),
        ({"kind": "teleport"}, ValueError, "not feedback"),
        ({"kind": "shaping"}, ValueError, "not feedback"),
        ("skip", TypeError, "feedback must be"),
        (None, TypeError, "feedback must be"),
    ],
)
def test_bad_answers_are_refused_and_the_query_stays_open(feedback, error, message):
    s, query = session()
    before = s.state()
    with pytest.raises(error, match=message):
        s.answer(feedback)
    assert s.state() == before
    assert isinstance(s.next_step(), ibo.Query)


def test_calls_out_of_order_raise_ibo_error():
    s, query = session()
    with pytest.raises(ibo.IboError, match="out of order"):
        s.tell(1.0)  # a query is open, no point
    x = s.answer(ibo.Shaping(query.x_best))
    with pytest.raises(ibo.IboError, match="out of order"):
        s.answer(ibo.Skip())  # answered already
    with pytest.raises(ValueError, match="differs from the open point"):
        s.tell(1.0, x=x + 0.1)
    with pytest.raises(ValueError, match="not a finite number"):
        s.tell(math.nan)
    s.tell(1.0)
    with pytest.raises(ibo.IboError, match="out of order"):
        s.tell(1.0)  # told twice


@pytest.mark.parametrize(
    "make, error, message",
    [
        (lambda: ibo.InteractiveSession(BOUNDS, mode="teleop"), ValueError, "unknown mode"),
        (lambda: ibo.InteractiveSession(BOUNDS, metric="often"), ValueError, "unknown interaction metric"),
        (lambda: ibo.InteractiveSession(BOUNDS, metric=5), TypeError, "metric must be"),
        (lambda: ibo.InteractiveSession(BOUNDS, sigma_pref=-1.0), ValueError, "preference_variance"),
        (lambda: ibo.Metric.regular(0), ValueError, "every"),
        (lambda: ibo.Metric.random(1.5), ValueError, "epsilon"),
        (lambda: ibo.Metric.improvement(0, 0.1), ValueError, "window"),
        (lambda: ibo.Metric.improvement(25, 0.1, "mean"), ValueError, "relative_to"),
        (lambda: ibo.InteractiveSession.from_state("{}"), ValueError, "not a valid InteractiveSession"),
        (lambda: ibo.SimulatedDecisionMaker([0.5], BOUNDS), ValueError, "1 entries"),
        (lambda: ibo.SimulatedDecisionMaker([0.5, 9.0], BOUNDS), ValueError, "outside"),
        (lambda: ibo.Task("pendulum"), ValueError, "cartpole"),
        (lambda: ibo.Task("reacher").evaluate([0.0]), ValueError, "has 1 values"),
        (lambda: ibo.Task("reacher").evaluate([math.nan] * ibo.Task("reacher").dim), ValueError, "is NaN"),
        (lambda: ibo.TestFunction("nope"), ValueError, "unknown"),
        (lambda: ibo.TestFunction("branin")([1.0]), ValueError, "2 parameters"),
    ],
)
def test_other_bad_input(make, error, message):
    with pytest.raises(error, match=message):
        make()


def test_run_refuses_what_it_cannot_use():
    s = ibo.InteractiveSession(BOUNDS, mode="mixture")
    with pytest.raises(ValueError, match="pass dm="):
        s.run(lambda x: 0.0, budget=5)
    with pytest.raises(TypeError, match="objective must be"):
        s.run(3.0, budget=5)
    with pytest.raises(TypeError, match="dm must be"):
        s.run(lambda x: 0.0, dm=3.0, budget=5)
    b = ibo.InteractiveSession(BOUNDS, mode="baseline")
    with pytest.raises(ValueError, match="not a finite number"):
        b.run(lambda x: math.nan, budget=5)
    assert b.episode == 0
    with pytest.raises(TypeError):
        b.run(lambda x: "tall", budget=5)
    assert b.episode == 0


def test_environment_bad_actions():
    env = ibo.Task("reacher").environment()
    env.reset(0)
    with pytest.raises(ValueError, match="is NaN"):
        env.step([math.nan] * len(env.action_names))
    with pytest.raises(ValueError, match="3 components"):
        env.step([0.0] * (len(env.action_names) + 1))
    with pytest.raises(TypeError):
        env.step("left")


def test_one_point_to_predict_and_a_one_element_value_say_what_to_pass():
    """predict takes points of shape (m, d): one point x (the shape ask returns) is refused
    with how to pass it, where the message said a 1-d array was expected; a value given as a
    one-element array names itself, where numpy's 'only 0-dimensional arrays' came through."""
    opt = ibo.Optimizer([(0, 1), (0, 1)])
    opt.tell([0.1, 0.1], 1.0)
    for one in (np.array([0.5, 0.6]), [0.5, 0.6]):
        with pytest.raises(TypeError, match=r"this is one point: pass \[x\]"):
            opt.predict(one)
    mean, sd = opt.predict([[0.5, 0.6]])
    assert mean.shape == sd.shape == (1,)
    with pytest.raises(TypeError, match=r"y must be a number, got array\(\[1.5\]\)"):
        opt.tell([0.2, 0.2], np.array([1.5]))
    for flag in (True, np.bool_(False)):
        with pytest.raises(TypeError, match="y must be a number, got (np.)?(True|False)_? of type bool"):
            opt.tell([0.2, 0.2], flag)
    opt.tell([0.2, 0.2], np.float32(1.5))
    session = ibo.InteractiveSession([(0, 1), (0, 1)], mode="baseline", seed=0)
    session.next_step()
    with pytest.raises(TypeError, match="y must be a number"):
        session.tell(np.array([1.0]))
    assert len(opt) == 2 and session.episode == 0
