"""ibo against ibo: the library default and the same with some Optimizer keyword arguments
changed, on the peer suite with more seeds than the peer records have (the median of 10 seeds
flips on the functions where some seeds find the best basin and others do not).

    tools/peers/.venv/bin/python tools/peers/ab.py --kwargs '{"augmented_ei": true}' --seeds 30

Both run as run.py runs ibo (`run_ibo`): the harness's shared initial design, the same noise
draws, regret at `Optimizer.best`. Prints, per function and budget (30, 60, 100), the
ratio of the variant's median regret to the default's, and the geometric mean of the ratios over
the noiseless and over the noisy cells (a ratio below 1: the variant is better).
"""

import argparse
import json
import math
import os
import pathlib
import statistics
import sys
import time
from multiprocessing import Pool

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import suite  # noqa: E402


def regrets(job):
    key, seed, kwargs = job
    import run
    f = suite.by_key(key)
    rec = run.Recorder(f)
    run.run_ibo(f, seed, max(suite.BUDGETS), run.design(f, seed), suite.Objective(f, seed), rec, **kwargs)
    return [v - f.minimum for v in rec.values]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--kwargs", required=True, help="JSON object of Optimizer keyword arguments")
    parser.add_argument("--functions", default="all", help="comma-separated keys, or all")
    parser.add_argument("--seeds", type=int, default=30)
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args()
    kwargs = json.loads(args.kwargs)
    keys = [f.key for f in suite.SUITE] if args.functions == "all" else args.functions.split(",")
    jobs = [(k, s, kw) for k in keys for s in range(args.seeds) for kw in ({}, kwargs)]
    start = time.time()
    with Pool(args.jobs) as pool:
        results = iter(pool.map(regrets, jobs, chunksize=4))
    import ibo
    print(f"ibo {ibo.__version__}: {json.dumps(kwargs)} against the default, {args.seeds} seeds, "
          f"median regret ratio variant / default ({time.time() - start:.0f} s)")
    print(f"{'function':26s} " + " ".join(f"{b:>6d}" for b in suite.BUDGETS))
    logs = {"noiseless": [], "noisy": []}
    for key in keys:
        base, variant = [], []
        for _ in range(args.seeds):
            base.append(next(results))
            variant.append(next(results))
        cells = []
        for b in suite.BUDGETS:
            # 1e-12 keeps a ratio of two regrets of zero at 1.
            ratio = ((statistics.median(r[b - 1] for r in variant) + 1e-12)
                     / (statistics.median(r[b - 1] for r in base) + 1e-12))
            cells.append(ratio)
            logs["noisy" if suite.by_key(key).noise else "noiseless"].append(math.log(ratio))
        print(f"{key:26s} " + " ".join(f"{c:6.2f}" for c in cells))
    for group, values in logs.items():
        if values:
            print(f"geometric mean, {group}: {math.exp(statistics.mean(values)):.3f} over {len(values)} cells")


if __name__ == "__main__":
    main()
