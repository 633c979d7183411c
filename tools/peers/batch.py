"""Regret of ibo with q evaluations in flight against ibo sequential, on the peer suite (issue 15).

Every run starts from the shared initial design of run.py (told as such), up to 100 evaluations.
Two ways to keep q in flight:
- `--schedule batch`: ask q points at once (`Optimizer.ask_batch`), tell their results in a random
  order, ask the next q;
- `--schedule async` (what `ibo optimize --workers q` does): keep q points pending; each
  evaluation takes a random time (uniform between 0.5 and 1.5 times its mean, seeded), the one
  that finishes first is told and a new point asked in its place. The clock is simulated, so a
  run is reproducible and takes no longer than the asks.
Prints, per function and budget, the ratio of the median regret over the seeds to that of the
sequential ibo records in docs/results/peers/raw/ibo (which must belong to the installed ibo),
and the smallest distance between two points in flight at once (unit cube). With `--seeds` above
the 10 of the records, the sequential runs of the further seeds are made here, from the same
design, by the same ibo.

    tools/peers/.venv/bin/python tools/peers/batch.py [--q 4] [--schedule batch|async] [--fantasy believer] [--seeds 10] [--jobs 1]
"""

import argparse
import json
import pathlib
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import run  # noqa: E402
import suite  # noqa: E402


class Run:
    """One run from the shared design: the optimizer, the noisy objective, and the regret after
    each evaluation and the smallest distance between points in flight at once, as recorded."""

    def __init__(self, f, seed, fantasy):
        import ibo
        self.f, self.objective = f, suite.Objective(f, seed)
        self.opt = ibo.Optimizer(f.bounds(), direction="minimize", seed=seed,
                                 initial_points=suite.INITIAL_POINTS, pending_fantasy=fantasy)
        self.lo, self.hi = np.asarray(f.lower), np.asarray(f.upper)
        self.regret, self.closest = [], np.inf
        for x in run.design(f, seed):
            self.tell(x)

    def tell(self, x):
        self.opt.tell(x, self.objective(x))
        self.regret.append(self.f.value(np.asarray(self.opt.best[0])) - self.f.minimum)

    def apart(self, a, b):
        unit = lambda p: (p - self.lo) / (self.hi - self.lo)  # noqa: E731
        self.closest = min(self.closest, float(np.linalg.norm(unit(a) - unit(b))))


def one(f, seed, q, fantasy):
    r = Run(f, seed, fantasy)
    order = np.random.default_rng(seed)
    while len(r.opt) < max(suite.BUDGETS):
        batch = r.opt.ask_batch(min(q, max(suite.BUDGETS) - len(r.opt)))
        for i in range(len(batch)):
            for j in range(i + 1, len(batch)):
                r.apart(batch[i], batch[j])
        for i in order.permutation(len(batch)):
            r.tell(batch[i])
    return r.regret, r.closest


def one_async(f, seed, q, fantasy):
    r = Run(f, seed, fantasy)
    durations = np.random.default_rng(seed)
    budget = max(suite.BUDGETS)
    running = []  # (finish time, point)
    now = 0.0
    while len(r.opt) < budget:
        while len(running) < q and len(r.opt) + len(running) < budget:
            x = r.opt.ask()
            for _, other in running:
                r.apart(x, other)
            running.append((now + durations.uniform(0.5, 1.5), x))
        running.sort(key=lambda item: item[0])
        now, x = running.pop(0)
        r.tell(x)
    return r.regret, r.closest


def sequential_here(f, seed):
    r = Run(f, seed, "believer")
    while len(r.opt) < max(suite.BUDGETS):
        r.tell(r.opt.ask())
    return r.regret


def runs_of(job):
    """Both runs of one (function, seed): with q in flight, and sequential (None: the record)."""
    key, seed, q, schedule, fantasy, recorded = job
    f = suite.by_key(key)
    regret, closest = (one if schedule == "batch" else one_async)(f, seed, q, fantasy)
    return regret, closest, None if recorded else sequential_here(f, seed)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--q", type=int, default=4)
    parser.add_argument("--fantasy", default="believer")
    parser.add_argument("--schedule", choices=["batch", "async"], default="batch")
    parser.add_argument("--seeds", type=int, default=len(suite.SEEDS))
    parser.add_argument("--jobs", type=int, default=1, help="processes (one run each at a time)")
    args = parser.parse_args()
    commit = run.ibo_commit()
    logs, closest = [], np.inf
    recorded = len(suite.SEEDS)
    here = f"; sequential seeds {recorded}-{args.seeds - 1} run here" if args.seeds > recorded else ""
    print(f"ibo {commit}, q = {args.q}, {args.schedule} schedule, fantasy {args.fantasy}, "
          f"{args.seeds} seeds{here}: median regret with q in flight / sequential")
    print(f"{'function':24s} " + " ".join(f"{b:>7d}" for b in suite.BUDGETS))
    pool = ProcessPoolExecutor(args.jobs) if args.jobs > 1 else None
    for f in suite.SUITE:
        batch, sequential = [], []
        for seed in range(min(args.seeds, recorded)):
            record = json.loads(run.path_of("ibo", f.key, seed).read_text())
            if not record["versions"]["ibo"].endswith("+" + commit):
                raise SystemExit(f"{run.path_of('ibo', f.key, seed)} is not of ibo {commit}: run run.py --tools ibo first")
            sequential.append(record["regret"])
        jobs = [(f.key, seed, args.q, args.schedule, args.fantasy, seed < recorded)
                for seed in range(args.seeds)]
        for regret, c, own in (pool.map(runs_of, jobs) if pool else map(runs_of, jobs)):
            batch.append(regret)
            closest = min(closest, c)
            if own is not None:
                sequential.append(own)
        ratios = []
        for b in suite.BUDGETS:
            r = (np.median([x[b - 1] for x in batch]) + 1e-9) / (np.median([x[b - 1] for x in sequential]) + 1e-9)
            ratios.append(r)
            logs.append((b, np.log(r)))
        print(f"{f.key:24s} " + " ".join(f"{r:7.2f}" for r in ratios), flush=True)
    for b in suite.BUDGETS:
        values = [v for bb, v in logs if bb == b]
        within = sum(v <= np.log(1.3) for v in values)
        print(f"budget {b}: geometric mean of the ratios {np.exp(np.mean(values)):.3f}, median "
              f"{np.exp(np.median(values)):.3f}, worst {np.exp(max(values)):.2f}, "
              f"{within}/{len(values)} functions within 1.3")
    print(f"smallest distance between two points in flight at once (unit cube): {closest:.3g}")
    if pool:
        pool.shutdown()


if __name__ == "__main__":
    main()
