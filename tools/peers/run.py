"""Runs one tool on one (function, seed) of the suite and returns its record; `main` runs the
missing ones of a selection in parallel (one thread per process) and caches each record as JSON.

Every tool starts from the same initial design: the first INITIAL_POINTS points ibo's design
gives for the seed (a shifted Kronecker sequence), evaluated once, with the same noise draws.
Then each tool asks and is told one point at a time, up to the largest budget. After every
evaluation the record keeps the point the tool recommends and its noiseless value:
- ibo: `Optimizer.best` (best observed value);
- bayes_opt: `optimizer.max` (best observed);
- Optuna: `study.best_trial` (best observed);
- BoTorch: the best observed point (its tutorials' recommendation).
Each tool runs at its documented defaults:
- ibo 0.1 `ibo.Optimizer` (log-EI, Matern 3/2 or 5/2 by BIC, ARD with pooled lengthscales, no
  lengthscale prior, noise floor 1e-10, Yeo-Johnson output warping, a fitted constant prior mean
  with every other ask under the zero mean, 1024 + 256 candidates,
  4 polished);
- bayes_opt 3.4.0 `BayesianOptimization` (its default acquisition), `suggest`/`register`;
- Optuna `GPSampler(seed, n_startup_trials=10)` with the design enqueued, greenlet installed;
- BoTorch 0.18.1 `SingleTaskGP` (its default priors and Standardize), `fit_gpytorch_mll`,
  `LogExpectedImprovement`, `optimize_acqf(num_restarts=10, raw_samples=512)` on the unit cube.
"""

import json
import os
import pathlib
import platform
import subprocess
import sys
import time
import traceback

os.environ["OMP_NUM_THREADS"] = "1"
os.environ["MKL_NUM_THREADS"] = "1"
os.environ["OPENBLAS_NUM_THREADS"] = "1"

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE))
import suite  # noqa: E402

RAW = ROOT / "docs" / "results" / "peers" / "raw"
TOOLS = ("ibo", "bayes_opt", "optuna", "botorch")


# The sources that decide ibo's results: a commit that touches none of them (docs, records)
# keeps ibo's records valid.
IBO_SOURCES = ("crates/ibo-core", "crates/ibo-python", "python", "Cargo.lock")


def ibo_commit() -> str:
    """The last commit that changed ibo's sources (short hash)."""
    try:
        return subprocess.run(["git", "-C", str(ROOT), "log", "-1", "--format=%h", "--", *IBO_SOURCES],
                              capture_output=True, text=True, check=True).stdout.strip()
    except Exception:  # pragma: no cover
        return "unknown"


def versions():
    """The versions of every tool installed here (a peer that is not installed, as in a light venv
    that runs ibo alone, is recorded as None)."""
    import importlib

    import ibo
    found = {"ibo": f"{ibo.__version__}+{ibo_commit()}", "numpy": np.__version__,
             "python": platform.python_version()}
    for name in ("bayes_opt", "optuna", "botorch", "torch"):
        try:
            found[name] = importlib.import_module(name).__version__
        except ImportError:
            found[name] = None
    return found


def check_ibo_is_current():
    """The installed ibo wheel must be newer than the last commit that changed its sources, so
    that ibo's records belong to the commit they are tagged with."""
    import ibo
    built = pathlib.Path(ibo._ibo.__file__).stat().st_mtime
    changed = subprocess.run(["git", "-C", str(ROOT), "log", "-1", "--format=%ct", "--", *IBO_SOURCES],
                             capture_output=True, text=True, check=True).stdout.strip()
    if changed and built < int(changed):
        raise SystemExit("the installed ibo package is older than its sources: run tools/peers/setup.sh first")


def design(f: suite.Function, seed: int):
    import ibo
    opt = ibo.Optimizer(f.bounds(), direction="minimize", seed=seed, initial_points=suite.INITIAL_POINTS)
    return [opt.ask().tolist() for _ in range(suite.INITIAL_POINTS)]


class Recorder:
    def __init__(self, f):
        self.f = f
        self.values = []  # noiseless value of the recommended point after each evaluation
        self.observed = []
        self.ask_seconds = []

    def record(self, recommended):
        self.values.append(float(self.f.value(np.asarray(recommended, dtype=float))))


def run_ibo(f, seed, budget, points, objective, rec, **options):
    """ibo at its defaults; `options` are further Optimizer keyword arguments (ab.py)."""
    import ibo
    opt = ibo.Optimizer(f.bounds(), direction="minimize", seed=seed, initial_points=suite.INITIAL_POINTS,
                        **options)
    for x in points:
        y = objective(x)
        opt.tell(x, y)
        rec.observed.append(y)
        rec.record(opt.best[0])
    while len(opt) < budget:
        start = time.perf_counter()
        x = opt.ask()
        rec.ask_seconds.append(time.perf_counter() - start)
        y = objective(x)
        opt.tell(x, y)
        rec.observed.append(y)
        rec.record(opt.best[0])


def run_bayes_opt(f, seed, budget, points, objective, rec):
    from bayes_opt import BayesianOptimization
    names = [f"x{i:02d}" for i in range(f.dim)]
    pbounds = {n: (lo, hi) for n, lo, hi in zip(names, f.lower, f.upper)}
    opt = BayesianOptimization(f=None, pbounds=pbounds, random_state=seed, verbose=0, allow_duplicate_points=True)

    def best():
        return [opt.max["params"][n] for n in names]
    for x in points:
        y = objective(x)
        opt.register(params=dict(zip(names, x)), target=-y)
        rec.observed.append(y)
        rec.record(best())
    while len(rec.observed) < budget:
        start = time.perf_counter()
        params = opt.suggest()
        rec.ask_seconds.append(time.perf_counter() - start)
        x = [float(params[n]) for n in names]
        y = objective(x)
        opt.register(params=params, target=-y)
        rec.observed.append(y)
        rec.record(best())


def run_optuna(f, seed, budget, points, objective, rec):
    import optuna
    optuna.logging.set_verbosity(optuna.logging.ERROR)
    names = [f"x{i:02d}" for i in range(f.dim)]
    study = optuna.create_study(direction="minimize",
                                sampler=optuna.samplers.GPSampler(seed=seed, n_startup_trials=suite.INITIAL_POINTS))
    for x in points:
        study.enqueue_trial(dict(zip(names, x)))
    while len(rec.observed) < budget:
        start = time.perf_counter()
        trial = study.ask()
        x = [trial.suggest_float(n, lo, hi) for n, lo, hi in zip(names, f.lower, f.upper)]
        if len(rec.observed) >= suite.INITIAL_POINTS:
            rec.ask_seconds.append(time.perf_counter() - start)
        y = objective(x)
        study.tell(trial, y)
        rec.observed.append(y)
        rec.record([study.best_trial.params[n] for n in names])


def run_botorch(f, seed, budget, points, objective, rec):
    import torch
    from botorch.acquisition import LogExpectedImprovement
    from botorch.fit import fit_gpytorch_mll
    from botorch.models import SingleTaskGP
    from botorch.optim import optimize_acqf
    from gpytorch.mlls import ExactMarginalLogLikelihood
    torch.set_num_threads(1)
    torch.manual_seed(seed)
    dtype = torch.double
    lo, hi = np.asarray(f.lower), np.asarray(f.upper)
    X = [list((np.asarray(x) - lo) / (hi - lo)) for x in points]
    Y = []
    for x in points:
        y = objective(x)
        Y.append(-y)
        rec.observed.append(y)
        rec.record(points[int(np.argmax(Y))])
    unit = torch.stack([torch.zeros(f.dim, dtype=dtype), torch.ones(f.dim, dtype=dtype)])
    while len(rec.observed) < budget:
        start = time.perf_counter()
        train_x = torch.tensor(X, dtype=dtype)
        train_y = torch.tensor(Y, dtype=dtype).unsqueeze(-1)
        model = SingleTaskGP(train_x, train_y)
        fit_gpytorch_mll(ExactMarginalLogLikelihood(model.likelihood, model))
        acq = LogExpectedImprovement(model, best_f=train_y.max())
        candidate, _ = optimize_acqf(acq, bounds=unit, q=1, num_restarts=10, raw_samples=512)
        u = candidate.detach().squeeze(0).clamp(0, 1).tolist()
        rec.ask_seconds.append(time.perf_counter() - start)
        x = list(lo + (hi - lo) * np.asarray(u))
        y = objective(x)
        X.append(u)
        Y.append(-y)
        rec.observed.append(y)
        best = int(np.argmax(Y))
        rec.record(list(lo + (hi - lo) * np.asarray(X[best])))


RUNNERS = {"ibo": run_ibo, "bayes_opt": run_bayes_opt, "optuna": run_optuna, "botorch": run_botorch}


def path_of(tool, key, seed):
    return RAW / tool / f"{key}-seed{seed}.json"


def run_one(job):
    tool, key, seed, budget = job
    f = suite.by_key(key)
    points = design(f, seed)
    rec = Recorder(f)
    objective = suite.Objective(f, seed)
    started = time.perf_counter()
    try:
        RUNNERS[tool](f, seed, budget, points, objective, rec)
    except Exception:
        return {"tool": tool, "function": key, "seed": seed, "error": traceback.format_exc()}
    record = {
        "tool": tool, "function": key, "seed": seed, "dim": f.dim, "budget": budget,
        "minimum": f.minimum, "noise_sd": objective.sd, "versions": versions(),
        "regret": [v - f.minimum for v in rec.values], "observed": rec.observed,
        "ask_seconds": rec.ask_seconds, "seconds": time.perf_counter() - started,
        "design": points,
    }
    out = path_of(tool, key, seed)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(record))
    return record


def cached(tool, key, seed, budget, commit):
    p = path_of(tool, key, seed)
    if not p.exists():
        return False
    record = json.loads(p.read_text())
    if record.get("budget", 0) < budget:
        return False
    # ibo is rerun whenever the code changed; the peers' records stay valid.
    return tool != "ibo" or record["versions"]["ibo"].endswith("+" + commit)


def main():
    import argparse
    from concurrent.futures import ProcessPoolExecutor, as_completed
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--tools", default=",".join(TOOLS))
    parser.add_argument("--functions", default="all", help="comma-separated keys, or all")
    parser.add_argument("--seeds", type=int, default=len(suite.SEEDS))
    parser.add_argument("--budget", type=int, default=max(suite.BUDGETS))
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args()
    keys = [f.key for f in suite.SUITE] if args.functions == "all" else args.functions.split(",")
    commit = ibo_commit()
    if "ibo" in args.tools.split(","):
        check_ibo_is_current()
    jobs = [(t, k, s, args.budget) for t in args.tools.split(",") for k in keys for s in range(args.seeds)
            if not cached(t, k, s, args.budget, commit)]
    # Seed by seed, every tool: a partial run already compares all tools on the first seeds.
    order = {"ibo": 0, "bayes_opt": 1, "optuna": 2, "botorch": 3}
    jobs.sort(key=lambda j: (j[2], order[j[0]], suite.by_key(j[1]).dim))
    print(f"{len(jobs)} runs to do ({args.jobs} at a time)", flush=True)
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futures = {pool.submit(run_one, job): job for job in jobs}
        for done, future in enumerate(as_completed(futures), 1):
            record = future.result()
            if "error" in record:
                print(f"[{done}/{len(jobs)}] {record['tool']} {record['function']} seed {record['seed']}: FAILED\n{record['error']}", flush=True)
            else:
                print(f"[{done}/{len(jobs)}] {record['tool']:9s} {record['function']:24s} seed {record['seed']}: "
                      f"regret@60 {record['regret'][59]:.4g}, {record['seconds']:.1f} s", flush=True)


if __name__ == "__main__":
    main()
