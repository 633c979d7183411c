"""An Optuna sampler backed by ibo, for studies over float parameters.

    >>> import optuna, ibo.optuna
    >>> study = optuna.create_study(sampler=ibo.optuna.IboSampler(seed=0))
    >>> study.optimize(objective, n_trials=60)

Float parameters (``suggest_float``, log scale included: it is searched in log space) are
optimized jointly by ibo's GP-BO over the intersection of the parameters all completed trials
share, as Optuna's own GPSampler does. Every other kind (integers, categoricals, stepped floats)
is drawn by Optuna's ``RandomSampler``, with a warning once per parameter. The first trial, which
has no completed trial to learn from, is drawn by ``RandomSampler`` too. Single-objective
studies only.

Within one study, trials are told to one ibo optimizer in the order they complete, so a
sequential study asks exactly the points ``ibo.Optimizer`` would. A trial's point is pending
while the trial runs (with ``n_jobs > 1`` later asks keep away from it). When it completes, its
parameters are told at once; a trial that is pruned or fails gives its point up
(``Optimizer.abandon``: it has no value, and a later trial may ask it again). The sampler may be
shared by the threads of ``study.optimize(..., n_jobs=N)``.
"""

import math
import threading
import warnings
from typing import Any, Dict, List, Optional, Sequence, Set, Tuple

try:
    import optuna
    from optuna.distributions import BaseDistribution, FloatDistribution
    from optuna.samplers import BaseSampler, RandomSampler
    from optuna.search_space import IntersectionSearchSpace
    from optuna.study import Study, StudyDirection
    from optuna.trial import FrozenTrial, TrialState
except ImportError as error:  # pragma: no cover - exercised only without optuna
    raise ImportError("ibo.optuna needs optuna: pip install optuna") from error

import numpy as np

from ._ibo import Optimizer

__all__ = ["IboSampler"]


def _supported(distribution: BaseDistribution) -> bool:
    return (
        isinstance(distribution, FloatDistribution)
        and distribution.step is None
        and not distribution.single()
    )


def _to_search(distribution: FloatDistribution, value: float) -> float:
    return math.log(value) if distribution.log else float(value)


def _from_search(distribution: FloatDistribution, value: float) -> float:
    low, high = distribution.low, distribution.high
    out = math.exp(value) if distribution.log else float(value)
    return min(max(out, low), high)


def _bounds(distribution: FloatDistribution) -> Tuple[float, float]:
    if distribution.log:
        return math.log(distribution.low), math.log(distribution.high)
    return float(distribution.low), float(distribution.high)


class IboSampler(BaseSampler):
    """Optuna sampler on ibo's ``Optimizer``.

    ``seed`` seeds ibo and the fallback sampler (``None``: a random seed);
    ``n_startup_trials`` is ibo's quasi-random initial design; any other keyword
    (``kernel``, ``acquisition``, ``candidates``, ...) goes to ``ibo.Optimizer``.
    """

    def __init__(self, seed: Optional[int] = None, n_startup_trials: int = 10,
                 **optimizer_options: Any):
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1)[0])
        self._seed = int(seed)
        self._n_startup_trials = int(n_startup_trials)
        self._options = dict(optimizer_options)
        for reserved in ("bounds", "names", "direction", "seed", "initial_points"):
            if reserved in self._options:
                raise ValueError(
                    f"IboSampler sets '{reserved}' itself (from the study and seed/"
                    "n_startup_trials); leave it out"
                )
        # Bad options fail here, not at the first trial that uses them.
        Optimizer([(0.0, 1.0)], **self._options)
        self._independent = RandomSampler(seed=self._seed)
        self._space = IntersectionSearchSpace()
        self._warned: set = set()
        # (study id, parameter names, told trial numbers, optimizer)
        self._cache: Optional[Tuple[Any, Tuple[str, ...], Set[int], Optimizer]] = None
        # trial number -> (the optimizer that asked, the asked point), while the trial runs
        self._asked: Dict[int, Tuple[Optimizer, Any]] = {}
        self._lock = threading.Lock()

    def __getstate__(self) -> Dict[str, Any]:
        state = self.__dict__.copy()
        del state["_lock"]
        return state

    def __setstate__(self, state: Dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._lock = threading.Lock()

    def reseed_rng(self) -> None:
        self._independent.reseed_rng()

    def infer_relative_search_space(self, study: Study, trial: FrozenTrial
                                    ) -> Dict[str, BaseDistribution]:
        if len(study.directions) > 1:
            raise ValueError("IboSampler optimizes one objective; this study has several")
        space = self._space.calculate(study)
        return {name: d for name, d in sorted(space.items()) if _supported(d)}

    def _optimizer(self, study: Study, names: Tuple[str, ...],
                   space: Dict[str, BaseDistribution],
                   trials: Sequence[FrozenTrial]) -> Optimizer:
        key = (study._study_id, names)
        if self._cache is not None:
            cached_key, cached_names, told, optimizer = self._cache
            if (cached_key, cached_names) == (key, names):
                # Trials may complete in any order (n_jobs > 1): tell the ones not told yet,
                # in the order they completed.
                new = [t for t in trials if t.number not in told]
                new.sort(key=lambda t: (t.datetime_complete is None, t.datetime_complete,
                                        t.number))
                for t in new:
                    optimizer.tell(self._point(t, names, space), float(t.value))
                    told.add(t.number)
                return optimizer
        direction = "minimize" if study.direction == StudyDirection.MINIMIZE else "maximize"
        optimizer = Optimizer(
            [_bounds(space[n]) for n in names],
            names=list(names),
            direction=direction,
            seed=self._seed,
            initial_points=self._n_startup_trials,
            **self._options,
        )
        for t in trials:
            optimizer.tell(self._point(t, names, space), float(t.value))
        self._cache = (key, names, {t.number for t in trials}, optimizer)
        return optimizer

    @staticmethod
    def _point(trial: FrozenTrial, names: Tuple[str, ...],
               space: Dict[str, BaseDistribution]) -> List[float]:
        point = []
        for n in names:
            low, high = _bounds(space[n])
            point.append(min(max(_to_search(space[n], trial.params[n]), low), high))
        return point

    def sample_relative(self, study: Study, trial: FrozenTrial,
                        search_space: Dict[str, BaseDistribution]) -> Dict[str, Any]:
        if not search_space:
            return {}
        names = tuple(search_space)
        with self._lock:
            trials = [
                t for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
                if t.value is not None and math.isfinite(t.value)
                and all(n in t.params for n in names)
            ]
            optimizer = self._optimizer(study, names, search_space, trials)
            x = optimizer.ask()
            self._asked[trial.number] = (optimizer, x)
        return {n: _from_search(search_space[n], v) for n, v in zip(names, x)}

    def after_trial(self, study: Study, trial: FrozenTrial, state: TrialState,
                    values: Optional[Sequence[float]]) -> None:
        with self._lock:
            asked = self._asked.pop(trial.number, None)
            # The asked point is no longer pending. A completed trial's point (as its params
            # say, which an enqueued trial may have set otherwise) is told now: Optuna marks
            # the trial complete only after this call, so a trial of another thread that asks
            # in between would not see it, and with the point neither pending nor told it
            # could be asked again. Any other trial gives its point up.
            if asked is None:
                return
            optimizer, x = asked
            try:
                optimizer.abandon(x)
            except ValueError:  # told meanwhile (the same point by another trial)
                pass
            cache = self._cache
            if (state == TrialState.COMPLETE and values is not None and len(values) == 1
                    and math.isfinite(values[0]) and cache is not None and cache[3] is optimizer
                    and trial.number not in cache[2]
                    and all(n in trial.params for n in cache[1])):
                optimizer.tell(self._point(trial, cache[1], trial.distributions),
                               float(values[0]))
                cache[2].add(trial.number)

    def sample_independent(self, study: Study, trial: FrozenTrial, param_name: str,
                           param_distribution: BaseDistribution) -> Any:
        completed = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        if completed and not _supported(param_distribution) and param_name not in self._warned:
            self._warned.add(param_name)
            warnings.warn(
                f"IboSampler optimizes float parameters; '{param_name}' "
                f"({type(param_distribution).__name__}) is drawn by RandomSampler",
                stacklevel=2,
            )
        return self._independent.sample_independent(study, trial, param_name, param_distribution)
