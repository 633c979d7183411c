#!/usr/bin/env python3
"""Generate Yeo-Johnson references for ibo-core's output warping (crates/ibo-core/src/warp.rs).

Writes crates/ibo-core/tests/fixtures/yeo_johnson.json (path relative to the repository root;
override with --out), from scipy.stats:
- `transformed`: scipy.stats.yeojohnson(values, lmbda) for each lambda of LAMBDAS;
- `log_likelihood`: scipy.stats.yeojohnson_llf(lmbda, values) for each lambda of LAMBDAS
  (-n/2 log(var) + (lambda - 1) sum sign(x) log(|x| + 1), Yeo and Johnson 2000);
- `lambda_mle`: scipy.stats.yeojohnson_normmax(values) (Brent's method on the same
  likelihood), unbounded; ibo searches [0, 2], so its fit is this clamped to [0, 2] (one data
  set has its maximum above 2, to test the clamp).

The data sets are standardized samples (mean 0, population sd 1), as ibo warps them: one
skewed to the left (a minimization objective's few very bad values, oriented so that larger is
better), one with a heavier such tail, one skewed to the right, one nearly Gaussian. Deterministic: fixed seeds.
"""

import argparse
import json
import os

import numpy as np
import scipy
from scipy import stats

GENERATOR = "tools/reference/yeo_johnson_fixture.py"
REPO_ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
DEFAULT_OUT = os.path.join(REPO_ROOT, "crates", "ibo-core", "tests", "fixtures", "yeo_johnson.json")
LAMBDAS = [0.0, 0.3, 1.0, 1.7, 2.0]


def standardized(v):
    v = np.asarray(v, dtype=float)
    return (v - v.mean()) / v.std()


def datasets():
    rng = np.random.default_rng(20261220)
    # Minus a log-normal: a long tail of bad values on the left.
    left = standardized(-rng.lognormal(0.0, 0.5, size=40))
    heavy_left = standardized(-rng.lognormal(0.0, 1.0, size=40))
    # A gamma sample: a long tail on the right.
    right = standardized(rng.gamma(2.0, 1.0, size=30))
    near_normal = standardized(rng.normal(size=25))
    return {"left_skewed": left, "heavy_left": heavy_left, "right_skewed": right, "near_normal": near_normal}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default=DEFAULT_OUT)
    args = parser.parse_args()
    cases = []
    for name, values in datasets().items():
        mle = float(stats.yeojohnson_normmax(values))
        cases.append({
            "name": name,
            "values": values.tolist(),
            "lambdas": LAMBDAS,
            "transformed": [stats.yeojohnson(values, lmbda=l).tolist() for l in LAMBDAS],
            "log_likelihood": [float(stats.yeojohnson_llf(l, values)) for l in LAMBDAS],
            "lambda_mle": mle,
        })
    # Self-checks: lambda = 1 is the identity, and the maximum likelihood power is no worse than
    # any of the grid's.
    for c in cases:
        values = np.asarray(c["values"])
        if not np.allclose(c["transformed"][LAMBDAS.index(1.0)], values, rtol=0, atol=1e-14):
            raise SystemExit(f"{c['name']}: lambda 1 is not the identity")
        best = float(stats.yeojohnson_llf(c["lambda_mle"], values))
        if any(best < l - 1e-9 for l in c["log_likelihood"]):
            raise SystemExit(f"{c['name']}: lambda_mle is not the maximum")
    fixture = {
        "generator": GENERATOR,
        "library": f"scipy {scipy.__version__}, numpy {np.__version__}",
        "cases": cases,
    }
    with open(args.out, "w") as f:
        json.dump(fixture, f, indent=1)
        f.write("\n")
    print(f"wrote {args.out}: " + ", ".join(f"{c['name']} lambda {c['lambda_mle']:.4f}" for c in cases))


if __name__ == "__main__":
    main()
