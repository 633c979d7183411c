#!/usr/bin/env python3
"""Generate high-precision acquisition-function references for ibo-core.

Writes crates/ibo-core/tests/fixtures/acquisition.json (path relative to the
repository root; override with --out).

Closed forms for MAXIMISATION (Feith & Rueckert, eqs. 5-7):
    v   = mu - best - kappa
    z   = v / sigma
    EI  = v * Phi(z) + sigma * phi(z)
    PI  = Phi(z)
    UCB = mu + lambda * sigma
with Phi / phi the standard normal CDF / PDF. Everything is evaluated with
mpmath at 50 significant digits from the exact binary values of the double
inputs, and the results are rounded once to the nearest double.

log_ei = log(EI) and log_pi = log(PI) are always finite (they are computed in
high precision and are representable even where EI / PI underflow). "ei" and
"pi" are the correctly rounded doubles, 0.0 when they round to zero; the flags
"ei_underflow" / "pi_underflow" are true exactly in those cases. Each result is
recomputed at 100 digits and the script asserts the 50-digit value agrees.
"""

import argparse
import json
import math
import os
import sys

import mpmath
from mpmath import mp, mpf

GENERATOR = "tools/reference/acquisition_fixture.py"
REPO_ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
DEFAULT_OUT = os.path.join(REPO_ROOT, "crates", "ibo-core", "tests", "fixtures", "acquisition.json")

mp.dps = 50

# Nominal z values, from the "easy" region down into the deep tail.
# With sigma = 1, EI drops below the smallest subnormal double (2^-1074) at
# z = -38.3725 and PI at z = -38.4674; below z = -37.42 (EI) and -37.52 (PI) the
# values are subnormal (the z = -38 cases). So z = -40 and beyond have
# EI = PI = 0.0 in double precision and only log_ei / log_pi carry information.
Z_MAIN = [5.0, 3.0, 2.0, 1.0, 0.5, 0.0, -0.5, -1.0, -1.5, -2.0, -3.0, -4.0, -5.0,
          -6.0, -8.0, -10.0, -12.0, -15.0, -20.0, -25.0, -26.0, -30.0, -35.0, -37.0, -38.0, -40.0]
Z_TAIL = [-50.0, -100.0, -1000.0, -1e5]
Z_POS_EXTRA = [8.0, 10.0, 20.0]  # PI rounds to 1.0 here; log_pi is a tiny negative number

# (sigma, best, kappa) parameter sets: mu is chosen as best + kappa + z * sigma
# in double arithmetic, so z is only nominally the listed value; the exact z
# implied by the stored doubles is what gets reported.
PARAM_SETS = [
    (1.0, 0.0, 0.0),
    (0.3, 1.2, 0.01),
    (2.5, -0.7, 0.1),
]
LAMBDAS = [0.0, 1.0, 2.0, 3.5]

# Hand-picked cases (mu, sigma, best, kappa, lambda).
EXTRA_CASES = [
    (-0.5, 1.0, 0.0, 0.0, 2.0),        # EI = 0.19780...
    (0.0, 1.0, 0.0, 0.0, 1.0),         # z = 0: EI = phi(0) = 0.3989...
    (3.7, 1e-8, 3.7, 0.0, 1.0),        # sigma tiny, v = 0
    (1e-7, 1e-8, 0.0, 0.0, 1.0),       # sigma tiny, z = 10
    (-1e-7, 1e-8, 0.0, 0.0, 1.0),      # sigma tiny, z = -10
    (100.0, 40.0, 20.0, 5.0, 0.5),     # large scale
    (-250.0, 3.0, 0.0, 0.0, 1.0),      # z = -83.33...
    (0.25, 1e3, 0.125, 1e-3, 1.5),     # wide posterior, z ~ 1.2e-4
]

SMALLEST_SUBNORMAL = mpf(2) ** -1074


def to_double(x):
    """Round an mpf to the nearest double, subnormals included."""
    if x == 0:
        return 0.0
    # 60 significant decimal digits, then Python's correctly rounded parser.
    return float(mpmath.nstr(x, 60, strip_zeros=False, min_fixed=1, max_fixed=0))


def evaluate(mu, sigma, best, kappa, lam):
    """Return (z, ei, pi, log_ei, log_pi, ucb) as mpf at the current precision."""
    # In the lower tail v*Phi(z) and sigma*phi(z) cancel to about
    # 2*log10(|z|) digits, so EI is formed with that many guard digits and
    # then rounded back to the working precision.
    dps = mp.dps
    with mpmath.workdps(dps + 20):
        mu, sigma, best, kappa, lam = (mpf(t) for t in (mu, sigma, best, kappa, lam))
        v = mu - best - kappa
        z = v / sigma
        ei = v * mpmath.ncdf(z) + sigma * mpmath.npdf(z)
    ei = +ei  # round to working precision
    z = +z
    Phi = mpmath.ncdf(z)
    ucb = mu + lam * sigma
    # For z > 0, Phi(z) = 1 - Phi(-z) is close to 1 and log(Phi) would lose
    # the relative accuracy of the (tiny) result; use log1p of the tail.
    log_pi = mpmath.log1p(-mpmath.ncdf(-z)) if z > 0 else mpmath.log(Phi)
    return z, ei, Phi, mpmath.log(ei), log_pi, ucb


def rel_diff(a, b):
    if a == b:
        return mpf(0)
    return abs(a - b) / max(abs(a), abs(b))


def make_case(mu, sigma, best, kappa, lam):
    for t in (mu, sigma, best, kappa, lam):
        assert isinstance(t, float) and math.isfinite(t)
    assert sigma > 0.0
    vals = evaluate(mu, sigma, best, kappa, lam)
    with mpmath.workdps(100):
        check = evaluate(mu, sigma, best, kappa, lam)
        for name, a, b in zip(("z", "ei", "pi", "log_ei", "log_pi", "ucb"), vals, check):
            assert rel_diff(a, b) < mpf(10) ** -40, (name, mu, sigma, best, kappa, lam, a, b)
    z, ei, pi, log_ei, log_pi, ucb = vals
    assert ei > 0 and pi > 0, (mu, sigma, ei, pi)

    ei_d = to_double(ei)
    pi_d = to_double(pi)
    case = {
        "mean": mu,
        "std": sigma,
        "best": best,
        "kappa": kappa,
        "lambda": lam,
        "z": to_double(z),
        "ei": ei_d,
        "log_ei": to_double(log_ei),
        "pi": pi_d,
        "log_pi": to_double(log_pi),
        "ucb": to_double(ucb),
        "ei_underflow": ei_d == 0.0,
        "pi_underflow": pi_d == 0.0,
    }
    # The flags say "rounds to zero"; make sure no value sits in the half-ulp
    # window below the smallest subnormal where that differs from "< 2^-1074".
    for x, xd in ((ei, ei_d), (pi, pi_d)):
        assert (x < SMALLEST_SUBNORMAL) == (xd == 0.0), (mu, sigma, x)
    for key in ("z", "log_ei", "log_pi", "ucb"):
        assert math.isfinite(case[key]), (key, case)
    return case


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default=DEFAULT_OUT, help="output JSON path")
    args = parser.parse_args()

    cases = []
    for mu, sigma, best, kappa, lam in EXTRA_CASES:
        cases.append(make_case(mu, sigma, best, kappa, lam))
    k = 0
    for z in Z_MAIN + Z_POS_EXTRA + Z_TAIL:
        for sigma, best, kappa in PARAM_SETS:
            mu = best + kappa + z * sigma
            lam = LAMBDAS[k % len(LAMBDAS)]
            k += 1
            cases.append(make_case(mu, sigma, best, kappa, lam))

    first = cases[0]
    assert first["mean"] == -0.5 and first["std"] == 1.0 and first["best"] == 0.0 and first["kappa"] == 0.0
    assert abs(first["ei"] - 0.1977966) < 1e-7, first["ei"]

    doc = {
        "generator": GENERATOR,
        "library": f"mpmath {mpmath.__version__}",
        "cases": cases,
    }
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w", encoding="utf-8") as f:
        f.write("{\n")
        f.write(f' "generator": {json.dumps(doc["generator"])},\n')
        f.write(f' "library": {json.dumps(doc["library"])},\n')
        f.write(' "cases": [\n')
        f.write(",\n".join("  " + json.dumps(c, allow_nan=False) for c in cases))
        f.write("\n ]\n}\n")
    # sanity: the file is valid JSON and round-trips
    with open(args.out, encoding="utf-8") as f:
        assert json.load(f) == doc
    n_ei_uf = sum(c["ei_underflow"] for c in cases)
    n_pi_uf = sum(c["pi_underflow"] for c in cases)
    print(f"wrote {len(cases)} cases to {args.out} "
          f"({n_ei_uf} with EI underflow, {n_pi_uf} with PI underflow)", file=sys.stderr)


if __name__ == "__main__":
    main()
