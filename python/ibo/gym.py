"""The tasks' environments as Gymnasium environments, so that any agent can run on the same
simulators the optimizer uses.

    >>> import ibo.gym
    >>> env = ibo.gym.make("reacher")           # or gymnasium.make("ibo/Reacher-v0")
    >>> observation, info = env.reset(seed=0)
    >>> observation, reward, terminated, truncated, info = env.step(env.action_space.sample())

Needs ``gymnasium`` (``pip install gymnasium``). Observations are float64 vectors (unbounded
boxes); actions are a ``Discrete(n)`` for a discrete environment (CartPole) and a float64
``Box`` between the environment's limits otherwise (values outside it are clipped, as the
simulator's action spec says; an invalid discrete action raises). An episode ends with ``terminated`` when
the simulator ends it (goal, failure) and with ``truncated`` at its time limit.
"""

from typing import Any, Dict, Optional, Tuple

import numpy as np

try:
    import gymnasium
    from gymnasium import spaces
except ImportError as error:  # pragma: no cover - exercised only without gymnasium
    raise ImportError(
        "ibo.gym needs gymnasium: pip install gymnasium"
    ) from error

from ._ibo import Task

__all__ = ["IboEnv", "make"]

# Episode seeds are u64 (`Episode.seed`, `evaluation_seed`): every one of them is a start.
_SEED_LIMIT = 2**64


class IboEnv(gymnasium.Env):
    """A shipped task's simulator (``"cartpole"``, ``"reacher"``, ``"panda"``), stepped by
    actions. ``reset(seed=s)`` gives the start state the optimizer's episode with seed ``s``
    starts from."""

    metadata = {"render_modes": []}

    def __init__(self, task: str = "cartpole"):
        super().__init__()
        self.task = Task(task)
        self._env = self.task.environment()
        self.observation_space = spaces.Box(
            low=-np.inf,
            high=np.inf,
            shape=(len(self._env.observation_names),),
            dtype=np.float64,
        )
        if self._env.discrete is not None:
            self.action_space = spaces.Discrete(self._env.discrete)
        else:
            self.action_space = spaces.Box(
                low=np.asarray(self._env.action_minimum, dtype=np.float64),
                high=np.asarray(self._env.action_maximum, dtype=np.float64),
                dtype=np.float64,
            )
        self._needs_reset = True

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[np.ndarray, Dict[str, Any]]:
        if seed is not None and not 0 <= seed < _SEED_LIMIT:
            raise ValueError(
                f"seed={seed!r} is not an episode seed: give an integer in [0, 2**64), "
                "as Episode.seed is, or None for a random start")
        super().reset(seed=seed)
        if seed is not None:
            start = int(seed)
        else:
            start = int(self.np_random.integers(0, _SEED_LIMIT, dtype=np.uint64))
        observation = self._env.reset(start)
        self._needs_reset = False
        return observation, {"start_seed": start}

    def step(self, action: Any) -> Tuple[np.ndarray, float, bool, bool, Dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError("call reset() before step(), and again after an episode ends")
        if self._env.discrete is not None:
            if not self.action_space.contains(action):
                raise ValueError(f"action {action!r} is not one of {self.action_space}")
            values = [float(action)]
        else:
            # Values outside the box are clipped by the simulator, as its spec says.
            values = np.asarray(action, dtype=np.float64).reshape(-1)
            if values.shape != self.action_space.shape:
                raise ValueError(f"action has shape {np.shape(action)}; the action space is {self.action_space}")
        observation, reward, terminated, truncated = self._env.step(values)
        if terminated or truncated:
            self._needs_reset = True
        return observation, float(reward), bool(terminated), bool(truncated), {}


def make(task: str = "cartpole") -> IboEnv:
    """The Gymnasium environment of the shipped task ``task``."""
    return IboEnv(task)


# gymnasium.make("ibo/Reacher-v0") once ibo.gym is imported.
IDS = {
    "cartpole": "ibo/CartPole-v0",
    "reacher": "ibo/Reacher-v0",
    "panda": "ibo/Panda-v0",
    "cartpole-halton": "ibo/CartPoleHalton-v0",
    "reacher-near": "ibo/ReacherNear-v0",
    "panda-cartesian": "ibo/PandaCartesian-v0",
}
for _task, _id in IDS.items():
    if _id not in gymnasium.registry:
        gymnasium.register(id=_id, entry_point="ibo.gym:IboEnv", kwargs={"task": _task})
