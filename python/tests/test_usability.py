"""What a new user's review found (issue 14's follow-up): settings are never dropped silently,
the client and the session share the query type, results pickle, masks take 0/1, names read
as Python's, and bad options fail where they are given."""

import pickle
from concurrent.futures import ProcessPoolExecutor

import gymnasium
import numpy as np
import pytest

import ibo


def test_an_optimizer_s_settings_are_not_overridden_silently():
    opt = ibo.Optimizer([(0.0, 1.0)] * 2, direction="minimize", seed=3)
    for extra in ({"direction": "maximize"}, {"seed": 5}, {"names": ["a", "b"]}):
        with pytest.raises(ValueError, match="come from the Optimizer"):
            ibo.InteractiveSession(opt, **extra)
    session = ibo.InteractiveSession(opt)
    assert session.optimizer.direction == "minimize" and session.optimizer.config["seed"] == 3


def test_a_task_gives_bounds_and_names_and_directions_read_in_any_case():
    task = ibo.Task("reacher")
    session = ibo.InteractiveSession(task, direction="MAX")
    assert session.bounds == task.bounds and session.names == task.names
    assert ibo.Optimizer([(0, 1)], direction="Minimize").direction == "minimize"
    assert ibo.Optimizer(np.array([[0.0, 1.0], [2.0, 3.0]])).bounds == [(0.0, 1.0), (2.0, 3.0)]


def test_results_and_feedback_pickle_and_compare():
    session = ibo.InteractiveSession([(-1.0, 1.0)] * 2, mode="shaping", metric=ibo.Metric.regular(2), seed=1)
    episodes = session.run(lambda x: float(-(x ** 2).sum()), lambda q: ibo.Shaping(q.x_best * 0.5), budget=12)
    restored = pickle.loads(pickle.dumps(episodes))
    assert [e.to_dict() for e in restored] == [e.to_dict() for e in episodes]
    asked = [e for e in restored if e.feedback is not None]
    assert asked and all(a.feedback == b.feedback for a, b in zip(asked, [e for e in episodes if e.feedback is not None]))
    for feedback in (ibo.Shaping([0.5, 0.1]), ibo.Preference([True, False]), ibo.Mixture([0.1, 0.2], [1, 0]), ibo.Skip()):
        assert pickle.loads(pickle.dumps(feedback)) == feedback
    assert ibo.Skip() == {"kind": "skip"} and ibo.Skip() != ibo.Preference([True])
    task = pickle.loads(pickle.dumps(ibo.Task("panda")))
    assert task.name == "panda"
    query = ibo.Query(3, [0.1, 0.2], 1.5, [(0, 1), (0, 1)], allowed=["shaping"])
    again = pickle.loads(pickle.dumps(query))
    assert again.episode == 3 and again.allowed == ["shaping"] and again.x_best.tolist() == [0.1, 0.2]
    step = pickle.loads(pickle.dumps(ibo.Evaluate([0.3], "bo")))
    assert step.source == "bo"


def test_functions_metrics_and_simulated_dms_pickle_for_process_pools():
    """A process pool or Ray pickles what it ships to its workers: test functions (name and
    dimension), metrics and simulated DMs (settings and the position in the noise stream, so
    the copy answers the next query as the original does) come back equal."""
    for name, dim in (("branin", None), ("hartmann6", None), ("ackley", 5), ("styblinski-tang", 3)):
        f = ibo.TestFunction(name, dim)
        g = pickle.loads(pickle.dumps(f))
        x = np.linspace(0.1, 0.9, f.dim) * 0.5
        assert (g.name, g.dim, g(x)) == (f.name, f.dim, f(x))
    with ProcessPoolExecutor(1) as pool:
        f = ibo.TestFunction("hartmann6")
        assert pool.submit(f, [0.2] * 6).result() == f([0.2] * 6)
    for metric in (ibo.Metric.regular(7), ibo.Metric.random(0.5),
                   ibo.Metric.improvement(10, 0.2, relative_to="best")):
        assert repr(pickle.loads(pickle.dumps(metric))) == repr(metric)
    f = ibo.TestFunction("branin")
    dm = ibo.SimulatedDecisionMaker(f.minimizers[0], f.bounds, noise_sd=0.1, seed=4)
    query = ibo.Query(3, [0.0, 5.0], -20.0, f.bounds)
    dm(query)  # moves the noise stream on
    copy = pickle.loads(pickle.dumps(dm))
    assert [copy(query) for _ in range(3)] == [dm(query) for _ in range(3)]
    assert copy(query) != ibo.SimulatedDecisionMaker(f.minimizers[0], f.bounds, noise_sd=0.1,
                                                     seed=4)(query)
    with pytest.raises(ValueError, match="not a valid Metric state"):
        ibo._ibo._metric_from_json('{"kind": "weekly"}')
    with pytest.raises(ValueError, match="every"):
        ibo._ibo._metric_from_json('{"kind": "regular", "every": 0}')


def test_masks_take_0_and_1_and_lengths_are_checked_at_once():
    assert ibo.Preference([1, 0, 1]).preferred == [True, False, True]
    with pytest.raises(TypeError, match="True/False"):
        ibo.Preference([2])
    with pytest.raises(ValueError, match="one of each per parameter"):
        ibo.Mixture([1.0, 2.0], [True])


def test_messages_use_python_names():
    session = ibo.InteractiveSession([(0.0, 1.0)], mode="shaping")
    with pytest.raises(ibo.IboError) as error:
        session.answer(ibo.Skip())
    assert "Step::" not in str(error.value) and "ibo.Query" in str(error.value)
    with pytest.raises(ValueError) as error:
        ibo.Task("reacher").evaluate([0.0])
    assert "parameter_bounds()" not in str(error.value) and "Task.bounds" in str(error.value)
    with pytest.raises(ValueError, match="ucb_lambda"):
        ibo.Optimizer([(0, 1)], acquisition="ucb", ucb_lambda=-3.0)


def test_an_objective_that_returns_no_number_is_told_what_to_return():
    session = ibo.InteractiveSession([(0.0, 1.0)], mode="baseline")
    with pytest.raises(TypeError, match="returned None of type NoneType; return a float"):
        session.run(lambda x: None, budget=3)
    # A success flag or a one-element array is no return either (True was taken as 1.0).
    with pytest.raises(TypeError, match="returned True of type bool; return a float"):
        session.run(lambda x: True, budget=3)
    with pytest.raises(TypeError, match=r"returned array\(\[0.5\]\) of type ndarray"):
        session.run(lambda x: np.array([0.5]), budget=3)
    assert session.episode == 0


def test_bad_sampler_options_fail_where_they_are_given():
    import ibo.optuna
    with pytest.raises(ValueError, match="unknown kernel 'foo'"):
        ibo.optuna.IboSampler(kernel="foo")


def test_gym_ids_and_invalid_discrete_actions():
    import ibo.gym  # noqa: F401  (registers the ids)
    env = gymnasium.make("ibo/Reacher-v0")
    observation, _ = env.reset(seed=0)
    assert observation.shape == env.observation_space.shape
    cartpole = ibo.gym.make("cartpole")
    cartpole.reset(seed=0)
    with pytest.raises(ValueError, match="not one of Discrete"):
        cartpole.step(5)
    reacher = ibo.gym.make("reacher")
    reacher.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        reacher.step([0.0])


def test_modules_are_attributes_of_the_package():
    assert ibo.tasks.names()[:3] == ["cartpole", "reacher", "panda"]
    assert ibo.gym.make is not None and ibo.optuna.IboSampler is not None
