"""ibo.InteractiveSession: Algorithm 1 step by step and through the run loop, against
`ibo optimize --mode ...`, and what survives a failing objective."""

import json
import pickle
import subprocess
import sys
import time

import numpy as np
import pytest

import ibo


def sphere(x):
    return float(((np.asarray(x) - 1.0) ** 2).sum())


def test_the_run_loop_gives_the_run_of_ibo_optimize_mixture(ibo_bin):
    """`ibo optimize --mode mixture` with the simulated DM (reference: Branin's first
    minimizer) and the same loop from Python give the same episodes, answers included."""
    out = subprocess.run(
        [str(ibo_bin), "optimize", "--function", "branin", "--budget", "18", "--seed", "4",
         "--mode", "mixture", "--metric", "regular", "--every", "5", "--json"],
        capture_output=True, text=True, check=True,
    )
    rows = [r for r in map(json.loads, out.stdout.splitlines()) if "iteration" in r]
    f = ibo.TestFunction("branin")
    session = ibo.InteractiveSession(f.bounds, direction="minimize", seed=4, mode="mixture",
                                     metric=ibo.Metric.regular(5))
    dm = ibo.SimulatedDecisionMaker(f.minimizers[0], f.bounds)
    episodes = session.run(lambda x: f(x), dm, budget=18)
    assert [e.source for e in episodes] == [r["source"] for r in rows]
    assert [e.x.tolist() for e in episodes] == [r["x"] for r in rows]
    assert [e.y for e in episodes] == [r["y"] for r in rows]
    for episode, row in zip(episodes, rows):
        if "feedback" in row:
            assert episode.feedback.kind == row["feedback"]["kind"]
            assert episode.feedback.x_user.tolist() == row["feedback"]["x_user"]
            assert episode.feedback.preferred == row["feedback"]["preferred"]
        else:
            assert episode.feedback is None
    assert session.sources.count("dm") == 2  # episodes 10 and 15
    assert session.interactions == 2


def test_step_by_step_with_every_kind_of_feedback():
    session = ibo.InteractiveSession([(-3.0, 3.0)] * 2, direction="minimize", mode="mixture",
                                     metric=ibo.Metric.regular(2), seed=1)
    answers = [
        ibo.Mixture([1.0, 1.0], [True, False]),
        ibo.Shaping([0.9, 1.1]),
        ibo.Preference([False, True]),
        ibo.Skip(),
        {"kind": "mixture", "x_user": [1.0, 0.9], "preferred": [True, True]},
    ]
    asked = 0
    while session.episode < 20:
        step = session.next_step()
        if isinstance(step, ibo.Query):
            assert step.allowed == ["mixture", "shaping", "preference"] or set(step.allowed) == {
                "mixture", "shaping", "preference"}
            assert step.best_return == session.best[1]
            answer = answers[asked % len(answers)]
            asked += 1
            x = session.answer(answer)
            if x is None:  # skip: this episode's BO point
                assert isinstance(answer, ibo.Skip)
                continue
            session.tell(sphere(x))
        else:
            assert step.source in ("init", "bo")
            session.tell(sphere(step.x), x=step.x)
    assert asked >= 5
    assert session.skipped, "the Skip was recorded"
    mean, variance = session.proposal
    assert mean.shape == (2,) and (variance > 0).all()
    assert session.best[1] < 0.5


def test_a_resumed_session_continues_at_the_same_step():
    session = ibo.InteractiveSession([(-3.0, 3.0)] * 2, mode="shaping",
                                     metric=ibo.Metric.regular(3), seed=2, direction="minimize")
    while True:
        step = session.next_step()
        if isinstance(step, ibo.Query):
            break
        session.tell(sphere(step.x))
    saved, pickled = session.state(), pickle.dumps(session)
    for restored in (ibo.InteractiveSession.from_state(saved), pickle.loads(pickled)):
        again = restored.next_step()
        assert isinstance(again, ibo.Query) and again.episode == step.episode
        x = restored.answer(ibo.Shaping(step.x_best * 0.5))
        restored.tell(sphere(x))
        assert restored.sources[-1] == "dm"
        following = restored.next_step()
        assert isinstance(following, ibo.Evaluate)
    # Both restorations took the same path.
    a = ibo.InteractiveSession.from_state(saved)
    b = pickle.loads(pickled)
    for s in (a, b):
        s.next_step()
        s.tell(sphere(s.answer(ibo.Shaping(step.x_best * 0.5))))
    assert np.array_equal(a.next_step().x, b.next_step().x)


def test_an_objective_exception_ends_the_run_with_its_traceback_and_keeps_every_episode():
    calls = []

    def robot(x):
        calls.append(x)
        if len(calls) == 7:
            raise RuntimeError("emergency stop pressed")
        return sphere(x)

    session = ibo.InteractiveSession([(-3.0, 3.0)] * 2, mode="baseline", direction="minimize")
    with pytest.raises(RuntimeError, match="emergency stop pressed") as caught:
        session.run(robot, budget=20)
    assert caught.traceback[-1].name == "robot"  # the frame that raised is kept
    assert session.episode == 6
    assert np.array_equal(session.X, np.array(calls[:6]))
    # The failed point is still open: the run resumes with it.
    assert np.array_equal(session.open_step.x, calls[6])
    episodes = session.run(sphere, budget=10)
    assert [e.episode for e in episodes] == [6, 7, 8, 9]
    assert np.array_equal(episodes[0].x, calls[6])


def test_a_dm_exception_and_a_callback_stop():
    session = ibo.InteractiveSession([(-3.0, 3.0)] * 2, mode="shaping", seed=3,
                                     metric=ibo.Metric.regular(4), direction="minimize")

    def dm(query):
        raise KeyError("the operator left")

    with pytest.raises(KeyError):
        session.run(sphere, dm, budget=20)
    # Regular every 4 after the 10 design points: the first query is at episode 12.
    assert session.episode == 12 and isinstance(session.open_step, ibo.Query)
    assert session.open_step.episode == 12
    seen = []

    def callback(episode):
        seen.append(episode.episode)
        return episode.episode < 14

    episodes = session.run(sphere, lambda q: ibo.Shaping(q.x_best), budget=30, callback=callback)
    assert seen == [12, 13, 14] and len(episodes) == 3
    assert episodes[0].source == "dm" and episodes[0].feedback.kind == "shaping"


def test_a_task_as_the_objective_uses_each_episodes_seed():
    task = ibo.Task("reacher")
    session = ibo.InteractiveSession(task.bounds, names=task.names, mode="mixture",
                                     metric=ibo.Metric.regular(6), seed=0)
    dm = ibo.SimulatedDecisionMaker(task.x_ref, task, seed=1)
    episodes = session.run(task, dm, budget=8)
    assert len(episodes) == 8
    for e in episodes:
        assert e.y == task.evaluate(e.x, seed=e.seed)


def test_the_simulated_dm_keeps_its_stream_across_runs():
    """Two runs of 12 with one DM equal one run of 24: the DM's noise stream carries on."""
    f = ibo.TestFunction("branin")

    def session():
        return ibo.InteractiveSession(f.bounds, direction="minimize", mode="shaping",
                                      metric=ibo.Metric.regular(3), seed=9)

    dm_a = ibo.SimulatedDecisionMaker(f.minimizers[0], f.bounds, noise_sd=0.05)
    a = session()
    a.run(lambda x: f(x), dm_a, budget=12)
    a.run(lambda x: f(x), dm_a, budget=24)
    dm_b = ibo.SimulatedDecisionMaker(f.minimizers[0], f.bounds, noise_sd=0.05)
    b = session()
    b.run(lambda x: f(x), dm_b, budget=24)
    assert np.array_equal(a.X, b.X)


def test_one_simulated_dm_cannot_answer_two_runs_at_once():
    """A run keeps its SimulatedDecisionMaker's stream to write it back when it ends, so a
    second run in another thread that is given the same DM raises IboError saying to give
    each its own (it panicked with 'Already borrowed'), and the first run finishes."""
    import threading

    f = ibo.TestFunction("branin")
    dm = ibo.SimulatedDecisionMaker(f.minimizers[0], f.bounds)
    started = threading.Event()

    def slow(x):
        started.set()
        time.sleep(0.01)
        return f(x)

    first = ibo.InteractiveSession(f.bounds, direction="minimize", mode="shaping",
                                   metric=ibo.Metric.regular(3), seed=1)
    worker = threading.Thread(target=lambda: first.run(slow, dm, budget=40))
    worker.start()
    assert started.wait(30)
    second = ibo.InteractiveSession(f.bounds, direction="minimize", mode="shaping", seed=2)
    with pytest.raises(ibo.IboError, match="a decision maker of its own"):
        second.run(lambda x: f(x), dm, budget=5)
    worker.join()
    assert first.episode == 40 and second.episode == 0


def test_an_optimizer_gives_its_settings():
    opt = ibo.Optimizer([(0.0, 1.0)] * 3, kernel="matern52", seed=11, initial_points=4)
    session = ibo.InteractiveSession(opt, mode="preference")
    assert session.optimizer.config["kernel"] == "matern52"
    assert session.optimizer.config["initial_points"] == 4
    assert session.mode == "preference"
    # PEI asks by its acquisition at every ask: auto's UCB for noisy fits is dropped, and a
    # weight given for it is refused rather than lost; the baseline mode keeps it.
    assert session.optimizer.config["noisy_acquisition"] is None
    weighted = ibo.Optimizer([(0.0, 1.0)] * 3, ucb_lambda=3.0)
    with pytest.raises(ValueError, match="which the mixture mode never uses"):
        ibo.InteractiveSession(weighted, mode="mixture")
    baseline = ibo.InteractiveSession(weighted, mode="baseline")
    assert baseline.optimizer.config["noisy_acquisition"] == {"kind": "ucb", "lambda": 3.0}


def test_episodes_in_flight_are_told_in_any_order():
    """Several robots: three points at once, told last first; one abandoned; the DM's answer in
    flight updates the proposal at once."""
    session = ibo.InteractiveSession([(-1.0, 1.0), (-1.0, 1.0)], direction="minimize", seed=4,
                                     metric=ibo.Metric.regular(5))

    def f(x):
        return float((x[0] - 0.3) ** 2 + (x[1] + 0.2) ** 2)

    a = session.next_step().x
    b = session.next_concurrent_step().x
    c = session.next_concurrent_step().x
    assert len(session.in_flight) == 2 and len({tuple(p) for p in (a, b, c)}) == 3
    for x in (c, b):
        session.tell(f(x), x=x)
    session.abandon(a)
    assert session.episode == 2 and session.in_flight == []
    with pytest.raises(ibo.IboError, match="neither the open evaluation nor in flight"):
        session.abandon(a)
    query = session.next_step()
    while not isinstance(query, ibo.Query):  # the regular metric asks at tickets 15, 20, ...
        session.tell(f(query.x))
        query = session.next_step()
    assert session.episode == 14, "ticket 15 = 14 told + the abandoned one"
    session.answer(ibo.Shaping(query.x_best * 0.5))
    bo = session.next_concurrent_step()
    assert session.interactions == 1, "the answer counts before its point is told"
    dm_point = session.in_flight[0]
    assert dm_point.source == "dm"
    session.tell(f(bo.x), x=bo.x)
    session.tell(f(dm_point.x), x=dm_point.x)
    assert session.sources[-2:] == ["bo", "dm"]


CRASHING_RUN = """
import os, sys
import numpy as np
import ibo

def sphere(x):
    if len(calls) == int(sys.argv[2]):
        os._exit(9)  # a crash: no exception, no cleanup
    calls.append(1)
    return float(((np.asarray(x) - 1.0) ** 2).sum())

calls = []
session = ibo.InteractiveSession([(-2.0, 2.0)] * 2, mode="shaping", seed=5,
                                 metric=ibo.Metric.regular(3), direction="minimize")
session.run(sphere, lambda q: ibo.Shaping(q.x_best * 0.5), budget=24, checkpoint=sys.argv[1])
"""


def test_a_checkpointed_run_killed_mid_episode_resumes_as_if_never_stopped(tmp_path):
    """run(checkpoint=path) writes the state after every answer and every told episode: a
    process that dies during its 18th evaluation leaves a checkpoint with 17 episodes (the
    DM's answers among them), and the session resumed from it runs the same 24 episodes as a
    run that never stopped."""
    script = tmp_path / "crashing_run.py"
    script.write_text(CRASHING_RUN)
    path = tmp_path / "run.json"
    done = subprocess.run([sys.executable, str(script), str(path), "17"], capture_output=True,
                          text=True)
    assert done.returncode == 9, done.stderr
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".run.json.writing")]
    resumed = ibo.InteractiveSession.from_state(path.read_text())
    assert resumed.episode == 17
    resumed.run(sphere, lambda q: ibo.Shaping(q.x_best * 0.5), budget=24)

    never_stopped = ibo.InteractiveSession([(-2.0, 2.0)] * 2, mode="shaping", seed=5,
                                           metric=ibo.Metric.regular(3), direction="minimize")
    never_stopped.run(sphere, lambda q: ibo.Shaping(q.x_best * 0.5), budget=24)
    assert never_stopped.sources[:17].count("dm") >= 2  # answers were checkpointed
    assert resumed.X.tolist() == never_stopped.X.tolist()
    assert resumed.sources == never_stopped.sources
    assert resumed.interactions == never_stopped.interactions


def test_a_checkpoint_that_cannot_be_written_stops_the_run_before_it_starts(tmp_path):
    session = ibo.InteractiveSession([(-2.0, 2.0)] * 2, mode="baseline", seed=1)
    with pytest.raises(ibo.IboError, match="cannot write the checkpoint"):
        session.run(sphere, budget=5, checkpoint=tmp_path / "missing" / "run.json")
    assert session.episode == 0


def test_inside_run_the_session_says_it_is_busy_and_keeps_every_episode():
    """A callback that reads the session during run() gets IboError saying what to use
    instead (before the lock it was RuntimeError "Already mutably borrowed"); the run ends
    with it and the episodes told before it stay."""
    session = ibo.InteractiveSession([(-2.0, 2.0)] * 2, mode="baseline", seed=1)
    with pytest.raises(ibo.IboError, match="checkpoint=path"):
        session.run(sphere, budget=8, callback=lambda episode: session.state() and None)
    assert session.episode == 1


def test_threads_share_a_session_of_episodes_in_flight():
    """Worker threads tell their returns while the main thread starts the next steps and
    another thread reads the session: every call waits for the one in progress, nothing is
    lost and every episode is told once."""
    import threading
    from concurrent.futures import ThreadPoolExecutor

    session = ibo.InteractiveSession([(-2.0, 2.0)] * 3, mode="baseline", seed=2,
                                     direction="minimize")
    errors, stop = [], threading.Event()

    def reader():
        while not stop.is_set():
            try:
                session.episode, session.best, session.in_flight, session.state()
            except Exception as error:  # noqa: BLE001 - collected and asserted below
                errors.append(error)

    def evaluate_and_tell(x):
        try:
            session.tell(sphere(x), x=x)
        except Exception as error:  # noqa: BLE001
            errors.append(error)

    watcher = threading.Thread(target=reader)
    watcher.start()
    with ThreadPoolExecutor(3) as pool:
        futures = []
        while session.episode + len(session.in_flight) < 25:
            if len(session.in_flight) >= 3:
                time.sleep(0.001)
                continue
            step = session.next_concurrent_step()
            futures.append(pool.submit(evaluate_and_tell, step.x))
        for future in futures:
            future.result()
    stop.set()
    watcher.join()
    assert errors == []
    # Every told value is that of its own point, and no point was handed out twice.
    assert [sphere(x) for x in session.X] == session.y.tolist()
    assert len({tuple(x) for x in session.X}) == session.episode >= 22


def test_a_thread_waiting_for_a_running_session_can_be_interrupted():
    """The main thread reads a session that another thread's run() holds: it waits, and
    Ctrl-C (SIGINT) interrupts the wait with KeyboardInterrupt instead of after the run."""
    import os
    import signal
    import threading

    session = ibo.InteractiveSession([(-2.0, 2.0)] * 2, mode="baseline", seed=3)
    started = threading.Event()

    def slow(x):
        started.set()
        time.sleep(0.05)
        return sphere(x)

    runner = threading.Thread(target=lambda: session.run(slow, budget=40))
    runner.start()
    started.wait()
    threading.Timer(0.2, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
    with pytest.raises(KeyboardInterrupt):
        session.episode
    assert runner.is_alive()  # interrupted during the run (40 episodes of 0.05 s), not after
    runner.join()
    assert session.episode == 40


def test_a_simulated_dm_of_another_dimension_is_refused():
    """A SimulatedDecisionMaker built for another task skipped every query, so the run was a
    baseline run that nobody noticed (0 interactions); now the run and a direct query raise
    ValueError before anything runs or answers."""
    bounds = [(0.0, 1.0)] * 3
    for k in (2, 4):
        dm = ibo.SimulatedDecisionMaker([0.3] * k, [(0.0, 1.0)] * k)
        session = ibo.InteractiveSession(bounds, mode="mixture", seed=0,
                                         metric=ibo.Metric.regular(every=5))
        with pytest.raises(ValueError, match=f"reference point of {k} parameters, but the session has 3"):
            session.run(lambda x: -float(((x - 0.3) ** 2).sum()), dm, budget=16)
        assert session.episode == 0
        with pytest.raises(ValueError, match=f"reference point of {k} parameters"):
            dm(ibo.Query(0, [0.5] * 3, 1.0, bounds))
    dm = ibo.SimulatedDecisionMaker([0.3] * 3, bounds)
    session = ibo.InteractiveSession(bounds, mode="mixture", seed=0, metric=ibo.Metric.regular(every=5))
    session.run(lambda x: -float(((x - 0.3) ** 2).sum()), dm, budget=16)
    assert session.interactions > 0
