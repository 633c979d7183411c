#!/usr/bin/env python3
"""Generate the scikit-learn GP reference fixture for ibo-core's Rust tests.

Writes crates/ibo-core/tests/fixtures/sklearn_gp.json (path relative to the
repository root; override with --out).

Conventions (must match the Rust side):
  k(x, x') = s2 * g(r),  r = sqrt(sum_i ((x_i - x'_i) / l_i)^2)   (ARD)
  g(r) = exp(-r)                                   "matern12"
         (1 + sqrt3 r) exp(-sqrt3 r)               "matern32"
         (1 + sqrt5 r + 5 r^2 / 3) exp(-sqrt5 r)   "matern52"
         exp(-r^2 / 2)                             "se"
  Noise variance sn2 is added to the diagonal of the training covariance only;
  zero prior mean; no output normalisation.

Two sklearn models are built per case:
  * "alpha model":  ConstantKernel(s2) * Base, alpha=sn2
        -> mean, latent variance (no noise at test points), LML;
  * "white model":  ConstantKernel(s2) * Base + WhiteKernel(sn2), alpha=0
        -> LML and its gradient wrt every log-hyperparameter, noise included.
The script asserts that both models agree on the LML, that sklearn's kernel
matrices match an independent numpy implementation of the formulas above,
that mean/variance/LML match an independent Cholesky computation, and that
the LML gradient matches central finite differences for every case.

The output is deterministic (fixed seeds) and every float is written with
Python's repr (shortest string that round-trips to the same double).
"""

import argparse
import json
import math
import os
import sys

import numpy as np
import scipy
import sklearn
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, Matern, WhiteKernel

GENERATOR = "tools/reference/sklearn_gp_fixture.py"
REPO_ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
DEFAULT_OUT = os.path.join(REPO_ROOT, "crates", "ibo-core", "tests", "fixtures", "sklearn_gp.json")

KERNELS = ["matern12", "matern32", "matern52", "se"]
NU = {"matern12": 0.5, "matern32": 1.5, "matern52": 2.5}


# --------------------------------------------------------------------------
# Data sets (shared by all four kernels)
# --------------------------------------------------------------------------

def smooth_fn(x):
    """A smooth test function on [0,1]^d (d = 2 or 3)."""
    val = np.sin(3.0 * x[:, 0]) + 0.5 * np.cos(5.0 * x[:, 1])
    if x.shape[1] > 2:
        val = val + x[:, 2] ** 2 - 0.3 * x[:, 0] * x[:, 2]
    return val


def dataset_d3():
    rng = np.random.default_rng(20240601)
    x_train = rng.uniform(0.0, 1.0, size=(12, 3))
    y_train = smooth_fn(x_train) + 0.05 * rng.standard_normal(12)
    x_test = rng.uniform(0.0, 1.0, size=(6, 3))
    return x_train, y_train, x_test


def dataset_d2_dup():
    """d=2, n=8 with training point 5 a duplicate of training point 2
    (same x, different y). The last test point coincides with training
    point 0, so the posterior variance there is small."""
    rng = np.random.default_rng(20240602)
    x_train = rng.uniform(0.0, 1.0, size=(8, 2))
    x_train[5] = x_train[2]
    y_train = smooth_fn(x_train) + 0.05 * rng.standard_normal(8)
    assert y_train[5] != y_train[2]
    x_test = rng.uniform(0.0, 1.0, size=(6, 2))
    x_test[5] = x_train[0]
    return x_train, y_train, x_test


CASE_SPECS = [
    # (suffix, dataset, lengthscales, s2, sn2)
    ("d3", dataset_d3, [0.3, 0.7, 1.5], 1.7, 1e-2),
    ("d2_dup", dataset_d2_dup, [0.2, 0.5], 0.6, 1e-4),
]


# --------------------------------------------------------------------------
# Independent numpy implementation (used only for cross-checks)
# --------------------------------------------------------------------------

def g_of_r(kernel, r):
    if kernel == "matern12":
        return np.exp(-r)
    if kernel == "matern32":
        a = math.sqrt(3.0) * r
        return (1.0 + a) * np.exp(-a)
    if kernel == "matern52":
        a = math.sqrt(5.0) * r
        return (1.0 + a + 5.0 * r * r / 3.0) * np.exp(-a)
    if kernel == "se":
        return np.exp(-0.5 * r * r)
    raise ValueError(kernel)


def numpy_kernel(kernel, a, b, ls, s2):
    diff = (a[:, None, :] - b[None, :, :]) / np.asarray(ls)[None, None, :]
    r = np.sqrt(np.sum(diff * diff, axis=-1))
    return s2 * g_of_r(kernel, r)


def numpy_posterior(k_train, k_cross, k_test_diag, y, sn2):
    n = len(y)
    chol = np.linalg.cholesky(k_train + sn2 * np.eye(n))
    alpha = scipy.linalg.cho_solve((chol, True), y)
    mean = k_cross @ alpha
    v = scipy.linalg.solve_triangular(chol, k_cross.T, lower=True)
    var = k_test_diag - np.sum(v * v, axis=0)
    lml = -0.5 * y @ alpha - np.sum(np.log(np.diag(chol))) - 0.5 * n * math.log(2.0 * math.pi)
    return mean, var, lml


# --------------------------------------------------------------------------
# sklearn models
# --------------------------------------------------------------------------

def base_kernel(kernel, ls):
    if kernel == "se":
        return RBF(length_scale=list(ls))
    return Matern(length_scale=list(ls), nu=NU[kernel])


def assert_close(name, a, b, rtol, atol=0.0):
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if not np.allclose(a, b, rtol=rtol, atol=atol):
        err = np.max(np.abs(a - b))
        raise AssertionError(f"{name}: mismatch (max abs err {err:.3e})\n{a}\n{b}")


def build_case(kernel, suffix, dataset, ls, s2, sn2):
    x_train, y_train, x_test = dataset()
    d = x_train.shape[1]
    assert len(ls) == d

    signal = ConstantKernel(constant_value=s2) * base_kernel(kernel, ls)

    # ---- alpha model: noise enters through alpha on the diagonal ----------
    gp_alpha = GaussianProcessRegressor(kernel=signal, alpha=sn2, optimizer=None, normalize_y=False)
    gp_alpha.fit(x_train, y_train)
    mean, std = gp_alpha.predict(x_test, return_std=True)
    variance = std ** 2
    lml_alpha = gp_alpha.log_marginal_likelihood_value_

    k_train = gp_alpha.kernel_(x_train)
    k_cross = gp_alpha.kernel_(x_test, x_train)

    # ---- white model: noise as a kernel hyperparameter --------------------
    white = signal + WhiteKernel(noise_level=sn2)
    gp_white = GaussianProcessRegressor(kernel=white, alpha=0.0, optimizer=None, normalize_y=False)
    gp_white.fit(x_train, y_train)
    theta = gp_white.kernel_.theta.copy()
    lml_white, grad = gp_white.log_marginal_likelihood(theta, eval_gradient=True)
    assert_close("LML alpha-model vs white-model", lml_alpha, lml_white, rtol=1e-12, atol=1e-12)

    # ---- map theta ordering to names by inspecting the hyperparameters ----
    idx = 0
    slots = {}
    for hp in gp_white.kernel_.hyperparameters:
        assert not hp.fixed, hp
        slots[hp.name] = list(range(idx, idx + hp.n_elements))
        idx += hp.n_elements
    assert idx == len(theta) == d + 2, (idx, len(theta))
    i_s2 = slots.pop("k1__k1__constant_value")
    i_ls = slots.pop("k1__k2__length_scale")
    i_sn2 = slots.pop("k2__noise_level")
    assert not slots, slots
    assert len(i_s2) == 1 and len(i_ls) == d and len(i_sn2) == 1
    # theta is log of the hyperparameters in that order
    assert_close("theta s2", math.exp(theta[i_s2[0]]), s2, rtol=1e-14)
    assert_close("theta ls", np.exp(theta[i_ls]), ls, rtol=1e-14)
    assert_close("theta sn2", math.exp(theta[i_sn2[0]]), sn2, rtol=1e-14)

    # ---- finite-difference check of the gradient ---------------------------
    h = 1e-5
    fd = np.empty_like(theta)
    for j in range(len(theta)):
        tp = theta.copy()
        tm = theta.copy()
        tp[j] += h
        tm[j] -= h
        fd[j] = (gp_white.log_marginal_likelihood(tp) - gp_white.log_marginal_likelihood(tm)) / (2 * h)
    scale = max(1.0, np.max(np.abs(grad)))
    rel = np.max(np.abs(fd - grad)) / scale
    assert rel < 1e-5, (kernel, suffix, rel, fd, grad)

    # ---- independent numpy cross-checks ------------------------------------
    assert_close("k_train vs numpy", k_train, numpy_kernel(kernel, x_train, x_train, ls, s2), rtol=1e-12, atol=1e-14)
    assert_close("k_cross vs numpy", k_cross, numpy_kernel(kernel, x_test, x_train, ls, s2), rtol=1e-12, atol=1e-14)
    # the white model's kernel adds sn2 only on the training diagonal
    assert_close("white K(X)", gp_white.kernel_(x_train), k_train + sn2 * np.eye(len(y_train)), rtol=1e-14, atol=0)
    assert_close("white K(X*, X)", gp_white.kernel_(x_test, x_train), k_cross, rtol=1e-14, atol=0)
    np_mean, np_var, np_lml = numpy_posterior(k_train, k_cross, np.full(len(x_test), s2), y_train, sn2)
    assert_close("mean vs numpy", mean, np_mean, rtol=1e-9, atol=1e-12)
    assert_close("variance vs numpy", variance, np_var, rtol=1e-7, atol=1e-12)
    assert_close("LML vs numpy", lml_alpha, np_lml, rtol=1e-12, atol=1e-12)
    assert np.all(variance > 0.0), variance

    case = {
        "name": f"{kernel}_{suffix}",
        "kernel": kernel,
        "lengthscales": [float(v) for v in ls],
        "signal_variance": float(s2),
        "noise_variance": float(sn2),
        "x_train": x_train.tolist(),
        "y_train": y_train.tolist(),
        "x_test": x_test.tolist(),
        "k_train": k_train.tolist(),
        "k_cross": k_cross.tolist(),
        "mean": mean.tolist(),
        "variance": variance.tolist(),
        "log_marginal_likelihood": float(lml_white),
        "lml_gradient": {
            "log_signal_variance": float(grad[i_s2[0]]),
            "log_lengthscales": [float(grad[i]) for i in i_ls],
            "log_noise_variance": float(grad[i_sn2[0]]),
        },
    }
    return case, rel


def check_finite(obj, path="$"):
    if isinstance(obj, float):
        assert math.isfinite(obj), path
    elif isinstance(obj, dict):
        for k, v in obj.items():
            check_finite(v, f"{path}.{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            check_finite(v, f"{path}[{i}]")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default=DEFAULT_OUT, help="output JSON path")
    args = parser.parse_args()

    cases = []
    for kernel in KERNELS:
        for suffix, dataset, ls, s2, sn2 in CASE_SPECS:
            case, rel = build_case(kernel, suffix, dataset, ls, s2, sn2)
            print(f"{case['name']:<18} lml={case['log_marginal_likelihood']:+.6f}  fd-grad rel err={rel:.2e}",
                  file=sys.stderr)
            cases.append(case)

    doc = {
        "generator": GENERATOR,
        "library": f"scikit-learn {sklearn.__version__}, numpy {np.__version__}",
        "cases": cases,
    }
    check_finite(doc)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w", encoding="utf-8") as f:
        json.dump(doc, f, indent=1, allow_nan=False)
        f.write("\n")
    print(f"wrote {len(cases)} cases to {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
