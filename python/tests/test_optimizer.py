"""ibo.Optimizer against the Rust optimizer: the same state gives the same next ask in both
languages, the same seed gives the same run as `ibo optimize --json`, pickling keeps
everything, and the GIL is released during an ask."""

import copy
import json
import pickle
import signal
import subprocess
import threading
import time

import numpy as np
import pytest

import ibo


def branin_run(seed: int, evaluations: int) -> ibo.Optimizer:
    f = ibo.TestFunction("branin")
    opt = ibo.Optimizer(f.bounds, direction="minimize", seed=seed)
    for _ in range(evaluations):
        x = opt.ask()
        opt.tell(x, f(x))
    return opt


def rust_ask(state_tool, state: str):
    out = subprocess.run([str(state_tool)], input=state, capture_output=True, text=True,
                         check=True)
    answer = json.loads(out.stdout)
    return answer["x"], answer["state"]


@pytest.mark.parametrize("rounds", [3, 12, 17])
def test_rust_state_to_python_to_rust_gives_the_same_next_ask(state_tool, rounds):
    """A state written by Rust, loaded in Python, asks the point Rust asks from it; the state
    Python writes after that ask gives Rust the same following point as Python's."""
    made = subprocess.run([str(state_tool), "new", "2", "7", str(rounds)], capture_output=True,
                          text=True, check=True)
    rust_state = made.stdout.strip()
    rust_x, _ = rust_ask(state_tool, rust_state)
    opt = ibo.Optimizer.from_state(rust_state)
    assert len(opt) == rounds
    python_x = opt.ask()
    assert python_x.tolist() == rust_x  # bit for bit
    f = ibo.TestFunction("branin")
    opt.tell(python_x, f(python_x))
    rust_next, _ = rust_ask(state_tool, opt.state())
    assert opt.ask().tolist() == rust_next


def test_the_same_seed_gives_the_run_of_ibo_optimize(ibo_bin):
    """`ibo optimize --function branin --json` and a Python ask/tell loop with the same seed
    evaluate the same points and values, bit for bit."""
    out = subprocess.run(
        [str(ibo_bin), "optimize", "--function", "branin", "--budget", "16", "--seed", "5",
         "--json"],
        capture_output=True, text=True, check=True,
    )
    lines = [json.loads(line) for line in out.stdout.splitlines()]
    rows = [line for line in lines if "iteration" in line]
    assert len(rows) == 16
    opt = branin_run(seed=5, evaluations=16)
    assert opt.X.tolist() == [row["x"] for row in rows]
    assert opt.y.tolist() == [row["y"] for row in rows]


def test_state_pickle_and_copy_continue_identically():
    opt = branin_run(seed=2, evaluations=13)
    copies = [
        ibo.Optimizer.from_state(opt.state()),
        pickle.loads(pickle.dumps(opt)),
        copy.deepcopy(opt),
        copy.copy(opt),
    ]
    expected = opt.ask()
    for other in copies:
        assert np.array_equal(other.ask(), expected)
        assert np.array_equal(other.X, opt.X)


def test_observations_best_and_prediction():
    opt = branin_run(seed=1, evaluations=20)
    assert opt.X.shape == (20, 2) and opt.y.shape == (20,)
    assert opt.X.dtype == np.float64
    x_best, y_best = opt.best
    assert y_best == opt.y.min()
    assert np.array_equal(x_best, opt.X[np.argmin(opt.y)])
    mean, sd = opt.predict(opt.X[:3])
    # Near-noiseless GP: the posterior mean interpolates the observations.
    assert np.allclose(mean, opt.y[:3], rtol=1e-3, atol=1e-2 * np.ptp(opt.y))
    assert (sd >= 0).all()
    assert len(opt.hyperparameters["lengthscales"]) == 2
    assert opt.config["direction"] == "minimize"


def test_recommend_passes_over_a_lucky_draw():
    # y = -(x - 0.3)^2 + noise (sd 0.05) at 40 points, and one lucky draw at x = 0.9 (true
    # value -0.36, told 0.2): `best` is the lucky draw, `recommend` a point near 0.3 whose
    # posterior mean lies below the lucky value.
    rng = np.random.default_rng(8)
    opt = ibo.Optimizer([(0.0, 1.0)], initial_points=5)
    assert opt.recommend() is None
    for x in (np.arange(40) + 0.5) / 40:
        opt.tell([x], float(-(x - 0.3) ** 2 + 0.05 * rng.normal()))
    opt.tell([0.9], 0.2)
    opt.abandon(opt.ask())  # the ask fits the GP
    assert opt.best[0][0] == 0.9
    x, mean = opt.recommend()
    assert abs(x[0] - 0.3) < 0.1 and -0.05 < mean < 0.2, (x, mean)


def test_model_choices_reach_the_core():
    bounds = [(0.0, 1.0)] * 3
    auto = ibo.Optimizer(bounds)
    assert auto.config["kernel"] == "matern32" and auto.config["kernel_alternatives"] == ["matern52"]
    assert auto.config["fit"]["lengthscales"] == "ard" and auto.config["fit"]["lengthscale_spread"] == 0.5
    fixed = ibo.Optimizer(bounds, kernel="matern52", lengthscales="isotropic")
    assert fixed.config["kernel"] == "matern52" and fixed.config["kernel_alternatives"] == []
    for _ in range(14):
        x = fixed.ask()
        fixed.tell(x, float(np.sin(3 * x[0]) + x[1]))
    lengthscales = fixed.hyperparameters["lengthscales"]
    assert len(set(lengthscales.tolist())) == 1, lengthscales
    with pytest.raises(ValueError, match="unknown lengthscales 'diagonal'"):
        ibo.Optimizer(bounds, lengthscales="diagonal")
    with pytest.raises(ValueError, match="lengthscale_spread"):
        ibo.Optimizer(bounds, lengthscale_spread=-1.0)


def test_batches_pending_points_and_abandon():
    opt = ibo.Optimizer([(-5.0, 10.0), (0.0, 15.0)], direction="minimize", seed=2)

    def branin(x):
        a, b, c, r, s, t = 1, 5.1 / (4 * np.pi**2), 5 / np.pi, 6, 10, 1 / (8 * np.pi)
        return float(a * (x[1] - b * x[0] ** 2 + c * x[0] - r) ** 2 + s * (1 - t) * np.cos(x[0]) + s)

    while len(opt) < 24:
        batch = opt.ask_batch(4)
        assert batch.shape == (4, 2) and opt.pending.shape == (4, 2)
        assert len({tuple(p) for p in batch.tolist()}) == 4
        for i in (2, 0, 3, 1):  # results arrive out of order
            opt.tell(batch[i], branin(batch[i]))
        assert opt.pending.shape == (0, 2)
    x = opt.ask()
    opt.abandon(x)
    assert opt.pending.shape == (0, 2)
    with pytest.raises(ValueError, match="not pending"):
        opt.abandon(x)
    # Pending points are part of the state.
    flight = opt.ask_batch(2)
    copy_ = ibo.Optimizer.from_state(opt.state())
    assert np.array_equal(copy_.pending, flight)
    assert np.array_equal(copy_.ask(), opt.ask())
    with pytest.raises(ValueError, match="unknown pending fantasy 'optimist'"):
        ibo.Optimizer([(0.0, 1.0)], pending_fantasy="optimist")


def test_output_warping_reaches_the_core_and_predictions_come_back_in_your_units():
    bounds = [(-2.0, 2.0)] * 2
    assert ibo.Optimizer(bounds).config["output_warping"] == "yeo-johnson"
    plain = ibo.Optimizer(bounds, output_warping="none")
    assert plain.config["output_warping"] == "none"
    # Rosenbrock-2: values from about 0 to 3600, skewed, minimized.
    def rosenbrock(x):
        return float(100 * (x[1] - x[0] ** 2) ** 2 + (1 - x[0]) ** 2)
    warped = ibo.Optimizer(bounds, direction="minimize", seed=2)
    for _ in range(20):
        x = warped.ask()
        warped.tell(x, rosenbrock(x))
    mean, sd = warped.predict(warped.X)
    spread = float(warped.y.max() - warped.y.min())
    assert spread > 100, spread
    assert np.all(np.abs(mean - warped.y) <= 1e-3 * spread), np.max(np.abs(mean - warped.y))
    assert np.all(np.isfinite(sd)) and np.all(sd >= 0)
    # The fitted power is visible: Rosenbrock's few huge values are a bad tail, compressed by a
    # power above 1; without a warping there is none.
    assert 1.0 < warped.output_warping_power <= 2.0, warped.output_warping_power
    assert plain.output_warping_power is None
    with pytest.raises(ValueError, match="unknown output warping 'box-cox'"):
        ibo.Optimizer(bounds, output_warping="box-cox")


def test_prior_mean_reaches_the_core():
    bounds = [(-2.0, 2.0)] * 2
    assert ibo.Optimizer(bounds).config["fit"]["prior_mean"] == "alternating"

    def sphere(x):
        return float(np.sum((np.asarray(x) - 0.5) ** 2))
    asks = {}
    for mean in ("zero", "constant", "alternating"):
        opt = ibo.Optimizer(bounds, direction="minimize", prior_mean=mean, seed=4)
        assert opt.config["fit"]["prior_mean"] == mean
        for _ in range(14):
            x = opt.ask()
            opt.tell(x, sphere(x))
        asks[mean] = opt.X
        # The level far from the data, in your units: the prediction far outside the box.
        far, _ = opt.predict([[60.0, -60.0]])
        assert opt.prior_mean_value == pytest.approx(float(far[0]), rel=1e-6, abs=1e-9)
        # The state keeps the mean.
        assert ibo.Optimizer.from_state(opt.state()).config["fit"]["prior_mean"] == mean
    # The design is the same; the model's asks are not.
    assert np.array_equal(asks["zero"][:10], asks["constant"][:10])
    assert not np.array_equal(asks["zero"], asks["constant"])
    assert ibo.Optimizer(bounds).prior_mean_value is None  # no fit yet
    with pytest.raises(ValueError, match="unknown prior mean 'linear'"):
        ibo.Optimizer(bounds, prior_mean="linear")


def test_empty_optimizer():
    opt = ibo.Optimizer([(0.0, 1.0)])
    assert opt.best is None and len(opt) == 0
    assert opt.X.shape == (0, 1) and opt.y.shape == (0,)
    assert opt.hyperparameters is None
    assert opt.names == ["x0"] and opt.direction == "maximize"


def test_tell_accepts_lists_tuples_and_arrays():
    opt = ibo.Optimizer([(0.0, 1.0), (0.0, 2.0)], names=["gain", "offset"])
    opt.tell([0.1, 0.2], 1.0)
    opt.tell((0.3, 0.4), 2.0)
    opt.tell(np.array([0.5, 0.6]), 3.0)
    opt.tell(np.array([0.7, 0.8], dtype=np.float32), 4)
    assert len(opt) == 4 and opt.names == ["gain", "offset"]
    assert opt.best[1] == 4.0


def test_the_gil_is_released_during_an_ask():
    """While one thread asks (tens of milliseconds at n = 80, d = 8), another Python thread
    runs: it records a time strictly inside the middle half of the ask. With the GIL held
    through the ask, no Python code could run then."""
    rng = np.random.default_rng(0)
    opt = ibo.Optimizer([(0.0, 1.0)] * 8, seed=0)
    for _ in range(80):
        x = rng.random(8)
        opt.tell(x, float(-((x - 0.3) ** 2).sum()))
    window = {}

    def ask():
        window["start"] = time.perf_counter()
        opt.ask()
        window["end"] = time.perf_counter()

    ticks = []
    worker = threading.Thread(target=ask)
    worker.start()
    while worker.is_alive():
        ticks.append(time.perf_counter())
        time.sleep(0.0005)
    worker.join()
    start, end = window["start"], window["end"]
    assert end - start > 0.01, "the ask is too short for this test"
    middle = [t for t in ticks if start + 0.25 * (end - start) < t < start + 0.75 * (end - start)]
    assert middle, f"no tick during the ask of {end - start:.3f} s"


def test_worker_threads_tell_while_the_main_thread_asks():
    """A thread pool evaluates and tells from its threads (done callbacks) while the main
    thread asks: every call waits for the one in progress, so every result is told once and
    nothing stays pending. (Before the optimizer took a lock, a tell during an ask raised
    RuntimeError "Already borrowed" and its result was lost.)"""
    from concurrent.futures import ThreadPoolExecutor

    opt = ibo.Optimizer([(0.0, 1.0)] * 4, seed=1, candidates=256)
    errors = []

    def f(x):
        time.sleep(0.002)
        return float(((x - 0.4) ** 2).sum())

    def tell_when_done(x):
        def done(future):
            try:
                opt.tell(x, future.result())
                len(opt), opt.best, opt.pending  # reads from the worker thread too
            except Exception as error:  # noqa: BLE001 - collected and asserted below
                errors.append(error)
        return done

    with ThreadPoolExecutor(4) as pool:
        for _ in range(40):
            while opt.pending.shape[0] >= 4:
                time.sleep(0.001)
            x = opt.ask()
            pool.submit(f, x).add_done_callback(tell_when_done(x))
    assert errors == []
    assert len(opt) == 40 and opt.pending.shape[0] == 0


def test_points_told_as_float32_are_the_asked_ones():
    """A float32 pipeline (torch, a robot controller) tells the asked points cast to float32:
    they are no longer pending, so later asks are not kept away from them. (At a tolerance of
    1e-9 of the range 36 of the 40 stayed pending and the best value after 40 evaluations was
    5.5e-4 against 3.1e-8.)"""
    opt = ibo.Optimizer([(-2.0, 2.0)] * 3, direction="minimize", seed=0)
    for _ in range(40):
        x = opt.ask().astype(np.float32)
        opt.tell(x, float(((x.astype(np.float64) - 0.5) ** 2).sum()))
    assert opt.pending.shape[0] == 0
    assert opt.best[1] < 1e-4
    session = ibo.InteractiveSession([(-2.0, 2.0)] * 2, mode="baseline", seed=0)
    step = session.next_step()
    session.tell(1.0, x=np.round(step.x, 6))
    assert session.episode == 1 and session.X[0].tolist() == step.x.tolist()


@pytest.mark.parametrize("q", [None, 3])
def test_an_interrupt_during_an_ask_leaves_no_point_pending(q):
    """A Ctrl-C (here a SIGALRM whose handler raises) that arrives while an ask runs without
    the GIL raises when the ask returns, and the points the caller never receives are given
    up. Before, they stayed pending for the rest of the run and later asks kept away from
    them: one point (or q) more than the caller received."""

    class Interrupted(Exception):
        pass

    def interrupt(signum, frame):
        raise Interrupted

    rng = np.random.default_rng(0)
    opt = ibo.Optimizer([(0.0, 1.0)] * 8, seed=0)
    for _ in range(80):
        x = rng.random(8)
        opt.tell(x, float(-((x - 0.3) ** 2).sum()))
    received = []
    previous = signal.signal(signal.SIGALRM, interrupt)
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.1)
        with pytest.raises(Interrupted):
            for _ in range(1000):
                received.append(opt.ask() if q is None else opt.ask_batch(q))
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    assert opt.pending.shape[0] == len(received) * (q or 1)
    pending = {tuple(p) for p in opt.pending}
    assert pending == {tuple(p) for x in received for p in np.atleast_2d(x)}


def test_the_parameter_of_another_acquisition_is_refused():
    """kappa belongs to EI, log-EI and PI, ucb_lambda to UCB: the other one would be dropped
    silently, so it is refused, naming what to pass instead."""
    with pytest.raises(ValueError, match='ucb_lambda is the weight of acquisition="ucb"'):
        ibo.Optimizer([(0, 1)], acquisition="ei", ucb_lambda=3.0)
    with pytest.raises(ValueError, match="UCB's parameter is ucb_lambda"):
        ibo.Optimizer([(0, 1)], acquisition="ucb", kappa=0.1)
    ucb = json.loads(ibo.Optimizer([(0, 1)], acquisition="ucb", ucb_lambda=3.0).state())
    ei = json.loads(ibo.Optimizer([(0, 1)], acquisition="ei", kappa=0.1).state())
    default = json.loads(ibo.Optimizer([(0, 1)]).state())
    assert ucb["config"]["acquisition"] == {"kind": "ucb", "lambda": 3.0}
    assert ei["config"]["acquisition"] == {"kind": "ei", "kappa": 0.1}
    assert default["config"]["acquisition"] == {"kind": "log-ei", "kappa": 0.0}
    # "auto", the default: log-EI, and UCB at the asks whose fit reads the values as noisy;
    # a named acquisition is used at every ask.
    assert default["config"]["noisy_acquisition"] == {"kind": "ucb", "lambda": 2.0}
    assert ucb["config"]["noisy_acquisition"] is None and ei["config"]["noisy_acquisition"] is None
    auto = ibo.Optimizer([(0, 1)], acquisition="auto", kappa=0.1, ucb_lambda=3.0).config
    assert auto["acquisition"] == {"kind": "log-ei", "kappa": 0.1}
    assert auto["noisy_acquisition"] == {"kind": "ucb", "lambda": 3.0}
    assert ibo.Optimizer([(0, 1)], acquisition="log-ei").config["noisy_acquisition"] is None
    with pytest.raises(ValueError, match="choose one of: auto, ei, log-ei, pi, ucb"):
        ibo.Optimizer([(0, 1)], acquisition="thompson")
    with pytest.raises(ValueError, match="lambda"):
        ibo.Optimizer([(0, 1)], acquisition="auto", ucb_lambda=-1.0)
    # augmented_ei turns auto's UCB off: its weight would be dropped.
    with pytest.raises(ValueError, match="which augmented_ei=True turns off"):
        ibo.Optimizer([(0, 1)], augmented_ei=True, ucb_lambda=3.0)
    augmented = ibo.Optimizer([(0, 1)], augmented_ei=True).config
    assert augmented["augmented_ei"] is True and augmented["noisy_acquisition"] is None


def test_current_acquisition_follows_the_fitted_noise():
    # Same told values, same seed: the default asks what UCB asks on noisy values and what
    # log-EI asks on noiseless ones, and current_acquisition says which.
    rng = np.random.default_rng(4)
    X = rng.uniform(0, 1, size=(30, 2))
    truth = -((X[:, 0] - 0.3) ** 2 + (X[:, 1] - 0.6) ** 2)

    def asked(y, **kwargs):
        opt = ibo.Optimizer([(0, 1), (0, 1)], seed=2, **kwargs)
        assert opt.current_acquisition == opt.config["acquisition"]  # before the first fit
        for x, v in zip(X, y):
            opt.tell(x, float(v))
        return opt.ask(), opt.current_acquisition, opt.hyperparameters

    noisy = truth + 0.05 * rng.normal(size=30)
    x, used, h = asked(noisy)
    assert h["noise_variance"] > 0.01 * h["signal_variance"]
    assert used == {"kind": "ucb", "lambda": 2.0}
    np.testing.assert_array_equal(x, asked(noisy, acquisition="ucb")[0])
    x, used, h = asked(truth)
    assert h["noise_variance"] < 0.01 * h["signal_variance"]
    assert used == {"kind": "log-ei", "kappa": 0.0}
    np.testing.assert_array_equal(x, asked(truth, acquisition="log-ei")[0])


def test_augmented_ei_reaches_the_core():
    bounds = [(0.0, 1.0)] * 2
    assert ibo.Optimizer(bounds).config["augmented_ei"] is False
    rng = np.random.default_rng(3)

    def noisy(x):
        return -float(np.sum((np.asarray(x) - 0.4) ** 2)) + 0.05 * float(rng.normal())
    asks = {}
    for augmented in (False, True):
        rng = np.random.default_rng(3)
        opt = ibo.Optimizer(bounds, augmented_ei=augmented, seed=5)
        assert opt.config["augmented_ei"] is augmented
        for _ in range(30):
            x = opt.ask()
            opt.tell(x, noisy(x))
        asks[augmented] = opt.X
        assert ibo.Optimizer.from_state(opt.state()).config["augmented_ei"] is augmented
    # The same noise draws and the same design; the noisy fit weights the asks differently.
    assert np.array_equal(asks[False][:10], asks[True][:10])
    assert not np.array_equal(asks[False], asks[True])
    with pytest.raises(ValueError, match="augmented_ei.*EI and log-EI only"):
        ibo.Optimizer(bounds, acquisition="ucb", augmented_ei=True)


@pytest.mark.parametrize("lower,upper", [(0.1, 0.3), (100.1, 100.3)])
def test_a_float32_cast_of_a_point_on_a_bound_is_told(lower, upper):
    """The optimizer often asks on a bound, and a float32 cast moves such a coordinate just
    outside it (0.3 becomes 0.30000001192..., 100.3 becomes 100.30000305, which is 1.5e-5 of
    that range): that is the asked point, recorded on the bound and no longer pending, as the
    session takes it. A point farther out is still refused."""
    opt = ibo.Optimizer([(lower, upper)] * 2, seed=0, initial_points=2)
    on_bound = 0
    for _ in range(25):
        x = opt.ask()
        on_bound += int(np.any((x == lower) | (x == upper)))
        cast = x.astype(np.float32)
        opt.tell(cast, float(x.sum()))
        told = opt.X[-1]
        assert np.all((told >= lower) & (told <= upper)), told
        assert np.allclose(told, x, rtol=1e-7, atol=0)
        assert opt.pending.shape[0] == 0
    assert on_bound > 0, "no ask on a bound: the test shows nothing"
    with pytest.raises(ValueError, match="outside its bounds"):
        opt.tell([lower, upper + 1e-3 * (upper - lower)], 1.0)
    assert len(opt) == 25


def test_abandoning_a_point_of_another_length_says_so():
    opt = ibo.Optimizer([(0.0, 1.0)] * 3, seed=0)
    with pytest.raises(ValueError, match="the point has 1 coordinates but the search space has 3") as error:
        opt.abandon([0.1])
    assert "invalid setting" not in str(error.value)
    with pytest.raises(ValueError, match="^the point is not pending"):
        opt.abandon([0.1, 0.2, 0.3])
    session = ibo.InteractiveSession([(0.0, 1.0)] * 3, mode="baseline", seed=0)
    session.next_step()
    with pytest.raises(ValueError, match="abandoned x"):
        session.abandon([0.2])
