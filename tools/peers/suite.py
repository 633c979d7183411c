"""The fixed benchmark suite of the peer comparison (issue 11), written down before any tuning.

18 standard test functions, dimensions 2 to 20, and 4 noisy variants. Formulas, domains and
minima are those of the Virtual Library of Simulation Experiments (Surjanovic and Bingham,
https://www.sfu.ca/~ssurjano/), except the rotated ellipsoid, which is BBOB's f10 (Hansen et al.,
"Real-parameter black-box optimization benchmarking 2009: noiseless functions definitions")
without its shift. Kinds: "multimodal", "ill-conditioned" (narrow curved or stretched valleys),
"smooth" (few basins, well scaled).

A noisy variant adds Gaussian noise to every sample with a standard deviation of a fixed
fraction (1 to 5 %) of the function's range over the domain. The range is the spread of the
function over 20 000 uniform points drawn with seed 0 (max - min), computed once. Regret is
always measured without noise, at the point a tool recommends.
"""

import math
from dataclasses import dataclass, field
from typing import Callable, List, Optional, Sequence

import numpy as np


@dataclass(frozen=True)
class Function:
    name: str
    dim: int
    lower: Sequence[float]
    upper: Sequence[float]
    minimum: float
    kind: str
    value: Callable[[np.ndarray], float] = field(repr=False)
    noise: float = 0.0  # noise sd as a fraction of the range; 0: noiseless

    @property
    def key(self) -> str:
        return self.name if not self.noise else f"{self.name}-noise{round(self.noise * 100)}"

    def bounds(self):
        return list(zip(self.lower, self.upper))


def box(d, lo, hi):
    return [lo] * d, [hi] * d


def branin(x):
    a, b, c, r, s, t = 1.0, 5.1 / (4 * math.pi ** 2), 5 / math.pi, 6.0, 10.0, 1 / (8 * math.pi)
    return a * (x[1] - b * x[0] ** 2 + c * x[0] - r) ** 2 + s * (1 - t) * math.cos(x[0]) + s


def six_hump_camel(x):
    x1, x2 = x
    return (4 - 2.1 * x1 ** 2 + x1 ** 4 / 3) * x1 ** 2 + x1 * x2 + (-4 + 4 * x2 ** 2) * x2 ** 2


def goldstein_price(x):
    x1, x2 = x
    a = 1 + (x1 + x2 + 1) ** 2 * (19 - 14 * x1 + 3 * x1 ** 2 - 14 * x2 + 6 * x1 * x2 + 3 * x2 ** 2)
    b = 30 + (2 * x1 - 3 * x2) ** 2 * (18 - 32 * x1 + 12 * x1 ** 2 + 48 * x2 - 36 * x1 * x2 + 27 * x2 ** 2)
    return a * b


def eggholder(x):
    x1, x2 = x
    return -(x2 + 47) * math.sin(math.sqrt(abs(x2 + x1 / 2 + 47))) - x1 * math.sin(math.sqrt(abs(x1 - (x2 + 47))))


HARTMANN_ALPHA = np.array([1.0, 1.2, 3.0, 3.2])
HARTMANN3_A = np.array([[3.0, 10, 30], [0.1, 10, 35], [3.0, 10, 30], [0.1, 10, 35]])
HARTMANN3_P = 1e-4 * np.array([[3689, 1170, 2673], [4699, 4387, 7470], [1091, 8732, 5547], [381, 5743, 8828]])
HARTMANN6_A = np.array([[10, 3, 17, 3.5, 1.7, 8], [0.05, 10, 17, 0.1, 8, 14], [3, 3.5, 1.7, 10, 17, 8], [17, 8, 0.05, 10, 0.1, 14]])
HARTMANN6_P = 1e-4 * np.array([[1312, 1696, 5569, 124, 8283, 5886], [2329, 4135, 8307, 3736, 1004, 9991],
                               [2348, 1451, 3522, 2883, 3047, 6650], [4047, 8828, 8732, 5743, 1091, 381]])


def hartmann(a, p):
    def f(x):
        return float(-np.sum(HARTMANN_ALPHA * np.exp(-np.sum(a * (np.asarray(x) - p) ** 2, axis=1))))
    return f


def rosenbrock(x):
    x = np.asarray(x)
    return float(np.sum(100 * (x[1:] - x[:-1] ** 2) ** 2 + (x[:-1] - 1) ** 2))


SHEKEL_C = np.array([0.1, 0.2, 0.2, 0.4, 0.4, 0.6, 0.3, 0.7, 0.5, 0.5])
SHEKEL_A = np.array([[4, 4, 4, 4], [1, 1, 1, 1], [8, 8, 8, 8], [6, 6, 6, 6], [3, 7, 3, 7], [2, 9, 2, 9],
                     [5, 5, 3, 3], [8, 1, 8, 1], [6, 2, 6, 2], [7, 3.6, 7, 3.6]], dtype=float)


def shekel(x):
    x = np.asarray(x)
    return float(-np.sum(1.0 / (np.sum((x - SHEKEL_A) ** 2, axis=1) + SHEKEL_C)))


def styblinski_tang(x):
    x = np.asarray(x)
    return float(0.5 * np.sum(x ** 4 - 16 * x ** 2 + 5 * x))


def ackley(x):
    x = np.asarray(x)
    d = len(x)
    return float(-20 * math.exp(-0.2 * math.sqrt(np.sum(x ** 2) / d)) - math.exp(np.sum(np.cos(2 * math.pi * x)) / d) + 20 + math.e)


def levy(x):
    w = 1 + (np.asarray(x) - 1) / 4
    return float(math.sin(math.pi * w[0]) ** 2
                 + np.sum((w[:-1] - 1) ** 2 * (1 + 10 * np.sin(math.pi * w[:-1] + 1) ** 2))
                 + (w[-1] - 1) ** 2 * (1 + math.sin(2 * math.pi * w[-1]) ** 2))


def rastrigin(x):
    x = np.asarray(x)
    return float(10 * len(x) + np.sum(x ** 2 - 10 * np.cos(2 * math.pi * x)))


def griewank(x):
    x = np.asarray(x)
    i = np.arange(1, len(x) + 1)
    return float(np.sum(x ** 2) / 4000 - np.prod(np.cos(x / np.sqrt(i))) + 1)


def michalewicz(x, m=10):
    x = np.asarray(x)
    i = np.arange(1, len(x) + 1)
    return float(-np.sum(np.sin(x) * np.sin(i * x ** 2 / math.pi) ** (2 * m)))


def zakharov(x):
    x = np.asarray(x)
    s = np.sum(0.5 * np.arange(1, len(x) + 1) * x)
    return float(np.sum(x ** 2) + s ** 2 + s ** 4)


def powell(x):
    x = np.asarray(x).reshape(-1, 4)
    return float(np.sum((x[:, 0] + 10 * x[:, 1]) ** 2 + 5 * (x[:, 2] - x[:, 3]) ** 2
                        + (x[:, 1] - 2 * x[:, 2]) ** 4 + 10 * (x[:, 0] - x[:, 3]) ** 4))


def rotated_ellipsoid(d, seed=11):
    """BBOB f10 without the shift: a conditioning of 1e6 along a fixed random rotation."""
    rng = np.random.default_rng(seed)
    q, r = np.linalg.qr(rng.normal(size=(d, d)))
    rotation = q * np.sign(np.diag(r))
    weights = 10.0 ** (6 * np.arange(d) / (d - 1))

    def f(x):
        z = rotation @ np.asarray(x)
        return float(np.sum(weights * z ** 2))
    return f


def _suite() -> List[Function]:
    F = Function
    functions = [
        F("branin", 2, [-5.0, 0.0], [10.0, 15.0], 0.397887357729738, "smooth", branin),
        F("six-hump-camel", 2, [-3.0, -2.0], [3.0, 2.0], -1.031628453489877, "multimodal", six_hump_camel),
        F("goldstein-price", 2, *box(2, -2.0, 2.0), 3.0, "ill-conditioned", goldstein_price),
        F("eggholder", 2, *box(2, -512.0, 512.0), -959.6406627208506, "multimodal", eggholder),
        F("hartmann3", 3, *box(3, 0.0, 1.0), -3.862779787332660, "multimodal", hartmann(HARTMANN3_A, HARTMANN3_P)),
        F("rosenbrock4", 4, *box(4, -5.0, 10.0), 0.0, "ill-conditioned", rosenbrock),
        F("shekel10", 4, *box(4, 0.0, 10.0), -10.536409816692046, "multimodal", shekel),
        F("hartmann6", 6, *box(6, 0.0, 1.0), -3.322368011415515, "multimodal", hartmann(HARTMANN6_A, HARTMANN6_P)),
        F("styblinski-tang8", 8, *box(8, -5.0, 5.0), -39.16616570377142 * 8, "multimodal", styblinski_tang),
        F("ackley10", 10, *box(10, -32.768, 32.768), 0.0, "multimodal", ackley),
        F("levy10", 10, *box(10, -10.0, 10.0), 0.0, "multimodal", levy),
        F("rastrigin10", 10, *box(10, -5.12, 5.12), 0.0, "multimodal", rastrigin),
        F("griewank10", 10, *box(10, -600.0, 600.0), 0.0, "multimodal", griewank),
        F("michalewicz10", 10, *box(10, 0.0, math.pi), -9.66015, "multimodal", michalewicz),
        F("powell12", 12, *box(12, -4.0, 5.0), 0.0, "ill-conditioned", powell),
        F("rosenbrock15", 15, *box(15, -5.0, 10.0), 0.0, "ill-conditioned", rosenbrock),
        F("zakharov20", 20, *box(20, -5.0, 10.0), 0.0, "ill-conditioned", zakharov),
        F("ellipsoid20", 20, *box(20, -5.0, 5.0), 0.0, "ill-conditioned", rotated_ellipsoid(20)),
    ]
    by_name = {f.name: f for f in functions}
    noisy = [("branin", 0.02), ("hartmann6", 0.05), ("levy10", 0.01), ("styblinski-tang8", 0.03)]
    for name, fraction in noisy:
        base = by_name[name]
        functions.append(Function(base.name, base.dim, base.lower, base.upper, base.minimum, base.kind,
                                  base.value, noise=fraction))
    return functions


SUITE = _suite()
BUDGETS = (30, 60, 100)
SEEDS = tuple(range(10))
INITIAL_POINTS = 10


def by_key(key: str) -> Function:
    for f in SUITE:
        if f.key == key:
            return f
    raise KeyError(f"no function '{key}' in the suite; known: {', '.join(f.key for f in SUITE)}")


_RANGES = {}


def value_range(f: Function) -> float:
    """max - min of f over 20 000 uniform points of its domain (seed 0)."""
    if f.name not in _RANGES:
        rng = np.random.default_rng(0)
        lo, hi = np.asarray(f.lower), np.asarray(f.upper)
        values = [f.value(lo + (hi - lo) * u) for u in rng.random((20000, f.dim))]
        _RANGES[f.name] = float(np.max(values) - np.min(values))
    return _RANGES[f.name]


class Objective:
    """What a tool evaluates: f plus the noise of the variant, from its own seeded stream."""

    def __init__(self, f: Function, seed: int):
        self.f = f
        self.sd = f.noise * value_range(f) if f.noise else 0.0
        self.rng = np.random.default_rng([seed, 7919])

    def __call__(self, x) -> float:
        y = self.f.value(np.asarray(x, dtype=float))
        return float(y + self.sd * self.rng.normal()) if self.sd else float(y)
