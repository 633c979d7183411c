"""ibo.optuna.IboSampler in real Optuna studies."""

import math
import warnings

import numpy as np
import optuna
import pytest

import ibo
import ibo.optuna

optuna.logging.set_verbosity(optuna.logging.WARNING)
BRANIN = ibo.TestFunction("branin")


def branin(trial):
    return BRANIN([trial.suggest_float("x", -5.0, 10.0), trial.suggest_float("y", 0.0, 15.0)])


def test_a_sequential_study_asks_the_points_of_ibo_optimizer():
    """After the first trial (drawn at random: nothing is known yet), every trial is the point
    an ibo.Optimizer with the same seed asks after being told the same trials."""
    study = optuna.create_study(sampler=ibo.optuna.IboSampler(seed=3))
    study.optimize(branin, n_trials=25)
    trials = study.trials
    opt = ibo.Optimizer([(-5.0, 10.0), (0.0, 15.0)], names=["x", "y"], direction="minimize",
                        seed=3, initial_points=10)
    opt.tell([trials[0].params["x"], trials[0].params["y"]], trials[0].value)
    for trial in trials[1:]:
        x = opt.ask()
        assert [trial.params["x"], trial.params["y"]] == x.tolist()
        opt.tell(x, trial.value)


def test_it_beats_random_search():
    """Median regret over 5 seeds after 25 trials on Branin (minimum 0.397887, Surjanovic and
    Bingham): below a tenth of Optuna's RandomSampler's (measured: 0.14 against 7.1)."""

    def regret(sampler):
        study = optuna.create_study(sampler=sampler)
        study.optimize(branin, n_trials=25)
        return study.best_value - 0.397887

    ibo_regret = np.median([regret(ibo.optuna.IboSampler(seed=s)) for s in range(5)])
    random_regret = np.median([regret(optuna.samplers.RandomSampler(seed=s)) for s in range(5)])
    assert ibo_regret < 0.1 * random_regret, (ibo_regret, random_regret)


def test_log_scale_and_maximize():
    def objective(trial):
        rate = trial.suggest_float("rate", 1e-5, 1e-1, log=True)
        return -(math.log10(rate) + 3.0) ** 2

    study = optuna.create_study(direction="maximize", sampler=ibo.optuna.IboSampler(seed=0))
    study.optimize(objective, n_trials=20)
    rates = [t.params["rate"] for t in study.trials]
    assert all(1e-5 <= r <= 1e-1 for r in rates)
    assert abs(math.log10(study.best_params["rate"]) + 3.0) < 0.2


def test_other_kinds_fall_back_with_a_warning():
    def objective(trial):
        x = trial.suggest_float("x", -1.0, 1.0)
        layers = trial.suggest_int("layers", 1, 4)
        kind = trial.suggest_categorical("kind", ["a", "b"])
        return x * x + layers + (0.5 if kind == "a" else 0.0)

    study = optuna.create_study(sampler=ibo.optuna.IboSampler(seed=1))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        study.optimize(objective, n_trials=14)
    messages = [str(w.message) for w in caught if "IboSampler" in str(w.message)]
    assert any("'layers'" in m for m in messages) and any("'kind'" in m for m in messages)
    assert len(messages) == 2  # once per parameter
    assert len(study.trials) == 14 and all(t.value is not None for t in study.trials)


def test_failed_and_pruned_trials_are_not_told():
    def objective(trial):
        x = trial.suggest_float("x", 0.0, 1.0)
        if trial.number in (2, 5):
            raise optuna.TrialPruned()
        if trial.number == 7:
            return float("nan")
        return (x - 0.25) ** 2

    sampler = ibo.optuna.IboSampler(seed=2)
    study = optuna.create_study(sampler=sampler)
    study.optimize(objective, n_trials=16, catch=())
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert len(complete) < 16
    assert abs(study.best_params["x"] - 0.25) < 0.05
    # Every ended trial gave its point up: nothing stays pending for later asks to keep away
    # from. Every completed trial is told as it ends (the last one used to wait for the next
    # ask), the failed and pruned ones are not.
    optimizer = sampler._cache[3]
    assert optimizer.pending.shape[0] == 0 and len(optimizer) == len(complete)


def test_a_study_with_two_threads_tells_every_completed_trial():
    """study.optimize(n_jobs=2): both threads ask and tell the one optimizer, which is never
    rebuilt although trials complete out of order (a rebuilt one asked design point 0 again);
    every completed trial is told once, as it completes (Optuna stores it as complete only after
    the sampler's after_trial, so a trial told at the next ask could be asked again by the other
    thread in between), no completed trial's point is asked again, and none stays pending. A
    pruned trial's point is given up: it has no value, and a later trial may ask it again."""
    def objective(trial):
        x = trial.suggest_float("x", -1.0, 1.0)
        y = trial.suggest_float("y", -1.0, 1.0)
        if trial.number % 5 == 4:
            raise optuna.TrialPruned()
        return (x - 0.3) ** 2 + (y + 0.2) ** 2

    sampler = ibo.optuna.IboSampler(seed=3, n_startup_trials=6)
    study = optuna.create_study(sampler=sampler)
    optimizers = set()
    study.optimize(objective, n_trials=30, n_jobs=2,
                   callbacks=[lambda s, t: optimizers.add(id(sampler._cache[3]))
                              if sampler._cache else None])
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert len(study.trials) == 30 and len(complete) == 24
    assert len(optimizers) == 1
    points = {(t.params["x"], t.params["y"]) for t in complete}
    assert len(points) == 24
    # Every completed trial is told by the time the study ends, and nothing is pending.
    optimizer = sampler._cache[3]
    assert len(optimizer) == 24, len(optimizer)
    assert optimizer.pending.shape[0] == 0
    sampler.sample_relative(study, study.ask(), sampler.infer_relative_search_space(study, None))
    assert len(sampler._cache[3]) == 24 and sampler._cache[3].pending.shape[0] == 1
    assert study.best_value < 0.05


def test_multi_objective_studies_are_refused():
    study = optuna.create_study(directions=["minimize", "minimize"],
                                sampler=ibo.optuna.IboSampler(seed=0))

    def objective(trial):
        x = trial.suggest_float("x", 0.0, 1.0)
        return x, 1 - x

    with pytest.raises(ValueError, match="one objective"):
        study.optimize(objective, n_trials=1)


def test_reserved_options_are_refused():
    with pytest.raises(ValueError, match="'direction'"):
        ibo.optuna.IboSampler(direction="minimize")
    sampler = ibo.optuna.IboSampler(seed=0, kernel="matern52")
    study = optuna.create_study(sampler=sampler)
    study.optimize(branin, n_trials=12)
    assert np.isfinite(study.best_value)
