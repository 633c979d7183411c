"""Regret of ibo with q evaluations in flight against ibo sequential, on the peer suite (issue 15).

Every run starts from the shared initial design of run.py (told as such), then asks batches of q
(`Optimizer.ask_batch`) and tells their results in a random order, up to 100 evaluations.
Prints, per function and budget, the ratio of the median regret over the seeds to that of the
sequential ibo records in docs/results/peers/raw/ibo (which must belong to the installed ibo),
and the smallest distance between two points of one batch (unit cube).

    tools/peers/.venv/bin/python tools/peers/batch.py [--q 4] [--fantasy believer] [--seeds 10]
"""

import argparse
import json
import pathlib
import sys

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import run  # noqa: E402
import suite  # noqa: E402


def one(f, seed, q, fantasy):
    import ibo
    objective = suite.Objective(f, seed)
    opt = ibo.Optimizer(f.bounds(), direction="minimize", seed=seed, initial_points=suite.INITIAL_POINTS,
                        pending_fantasy=fantasy)
    order = np.random.default_rng(seed)
    lo, hi = np.asarray(f.lower), np.asarray(f.upper)
    regret, closest = [], np.inf
    for x in run.design(f, seed):
        opt.tell(x, objective(x))
        regret.append(f.value(np.asarray(opt.best[0])) - f.minimum)
    while len(opt) < max(suite.BUDGETS):
        batch = opt.ask_batch(min(q, max(suite.BUDGETS) - len(opt)))
        unit = (batch - lo) / (hi - lo)
        for i in range(len(unit)):
            for j in range(i + 1, len(unit)):
                closest = min(closest, float(np.linalg.norm(unit[i] - unit[j])))
        for i in order.permutation(len(batch)):
            opt.tell(batch[i], objective(batch[i]))
            regret.append(f.value(np.asarray(opt.best[0])) - f.minimum)
    return regret, closest


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--q", type=int, default=4)
    parser.add_argument("--fantasy", default="believer")
    parser.add_argument("--seeds", type=int, default=len(suite.SEEDS))
    args = parser.parse_args()
    commit = run.ibo_commit()
    logs, closest = [], np.inf
    print(f"ibo {commit}, q = {args.q}, fantasy {args.fantasy}: median regret with q in flight / sequential")
    print(f"{'function':24s} " + " ".join(f"{b:>7d}" for b in suite.BUDGETS))
    for f in suite.SUITE:
        batch, sequential = [], []
        for seed in range(args.seeds):
            record = json.loads(run.path_of("ibo", f.key, seed).read_text())
            if not record["versions"]["ibo"].endswith("+" + commit):
                raise SystemExit(f"{run.path_of('ibo', f.key, seed)} is not of ibo {commit}: run run.py --tools ibo first")
            sequential.append(record["regret"])
            regret, c = one(f, seed, args.q, args.fantasy)
            batch.append(regret)
            closest = min(closest, c)
        ratios = []
        for b in suite.BUDGETS:
            r = (np.median([x[b - 1] for x in batch]) + 1e-9) / (np.median([x[b - 1] for x in sequential]) + 1e-9)
            ratios.append(r)
            logs.append((b, np.log(r)))
        print(f"{f.key:24s} " + " ".join(f"{r:7.2f}" for r in ratios), flush=True)
    for b in suite.BUDGETS:
        values = [v for bb, v in logs if bb == b]
        print(f"budget {b}: geometric mean of the ratios {np.exp(np.mean(values)):.3f}, worst {np.exp(max(values)):.2f}")
    print(f"smallest distance between two points of a batch (unit cube): {closest:.3g}")


if __name__ == "__main__":
    main()
