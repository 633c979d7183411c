"""The shipped tasks: a policy representation over a simulator, bounds on its parameters θ, and
a reference solution.

    >>> from ibo import tasks
    >>> cartpole = tasks.load("cartpole")
    >>> cartpole.evaluate(cartpole.x_ref, seed=0)   # J(θ)
    >>> trace = cartpole.rollout(cartpole.x_ref)     # states, actions, rewards as numpy arrays

Each task's environment can also be stepped action by action (``Task.environment()``), and
as a Gymnasium environment through ``ibo.gym.make(name)``.
"""

from typing import List

from ._ibo import Environment, Task, task_names

__all__ = ["Environment", "Task", "load", "names"]


def names() -> List[str]:
    """The names of the shipped tasks."""
    return list(task_names())


def load(name: str) -> Task:
    """The shipped task ``name`` with its defaults (``ValueError`` names the known ones)."""
    return Task(name)
