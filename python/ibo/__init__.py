"""ibo: Bayesian optimization with a human in the loop.

The optimizer, the interactive session (Algorithm 1 of Feith and Rueckert, with Preference
Expected Improvement), the simulated decision maker and the tasks run in Rust; this package is
their Python face.

    >>> import ibo
    >>> opt = ibo.Optimizer([(-5.0, 10.0), (0.0, 15.0)], direction="minimize", seed=1)
    >>> x = opt.ask()
    >>> opt.tell(x, float((x ** 2).sum()))

Modules: ``ibo.tasks`` (CartPole, Reacher, Panda), ``ibo.gym`` (the environments as Gymnasium
environments; needs gymnasium), ``ibo.client`` (a running ``ibo serve``), ``ibo.optuna`` (an
Optuna sampler; needs optuna). All are reachable as attributes after ``import ibo``.
"""

from ._ibo import (
    Environment,
    Episode,
    Evaluate,
    IboError,
    InteractiveSession,
    Metric,
    Mixture,
    Optimizer,
    Preference,
    Query,
    Shaping,
    SimulatedDecisionMaker,
    Skip,
    Task,
    TestFunction,
    __version__,
)
from . import tasks
from .client import Client, ClientError


def __getattr__(name):
    # ibo.gym and ibo.optuna need gymnasium and optuna: imported when first used.
    if name in ("gym", "optuna"):
        import importlib

        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module 'ibo' has no attribute '{name}'")


Feedback = (Shaping, Preference, Mixture, Skip)
"""The feedback classes, for ``isinstance(answer, ibo.Feedback)``."""

__all__ = [
    "Client",
    "ClientError",
    "Environment",
    "Episode",
    "Evaluate",
    "Feedback",
    "IboError",
    "InteractiveSession",
    "Metric",
    "Mixture",
    "Optimizer",
    "Preference",
    "Query",
    "Shaping",
    "SimulatedDecisionMaker",
    "Skip",
    "Task",
    "TestFunction",
    "__version__",
    "tasks",
]
