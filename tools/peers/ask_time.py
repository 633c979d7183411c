"""Time of one ask at n observations in d dimensions, from the same data, measured in one run:

* Rust: crates/ibo-core/examples/optimizer_state.rs `time K` (release build), each ask from a
  fresh copy of the state;
* Python: ibo.Optimizer.from_state(the same state), each ask from a fresh copy
  (`copy.copy`, a clone in Rust), timed around `ask()` alone, so the difference is the
  binding's own cost (argument and result conversion, releasing and taking the GIL);
* Optuna's GPSampler (torch, one thread) on a study holding the same n trials: `study.ask()`
  and the d `suggest_float` calls that trigger its sampling.

Rounds alternate Rust and Python so that both see the same machine state. Prints medians,
maxima and ratios. Usage (in the peer venv, after `pip install ./python` there):

    tools/peers/.venv/bin/python tools/peers/ask_time.py [--n 200] [--d 15] [--rounds 5]
"""

import argparse
import copy
import json
import os
import pathlib
import platform
import statistics
import subprocess
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np

import ibo

ROOT = pathlib.Path(__file__).resolve().parents[2]


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--n", type=int, default=200)
    parser.add_argument("--d", type=int, default=15)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--per-round", type=int, default=5)
    parser.add_argument("--optuna-asks", type=int, default=5)
    parser.add_argument("--json", type=str, default=None, help="write the raw times here")
    args = parser.parse_args()
    tool = ROOT / "target" / "release" / "examples" / "optimizer_state"
    if not tool.exists():
        raise SystemExit(f"build it first: cargo build --release -p ibo-core --example optimizer_state")
    # Both sides must run the same sources: a binary or a wheel older than ibo's last change
    # would compare two versions of the code.
    changed = subprocess.run(["git", "-C", str(ROOT), "log", "-1", "--format=%ct", "--", "crates/ibo-core"],
                             capture_output=True, text=True, check=True).stdout.strip()
    if changed and tool.stat().st_mtime < int(changed):
        raise SystemExit("the optimizer_state example is older than crates/ibo-core: "
                         "cargo build --release -p ibo-core --example optimizer_state")
    if changed and pathlib.Path(ibo._ibo.__file__).stat().st_mtime < int(changed):
        raise SystemExit("the installed ibo package is older than crates/ibo-core: run tools/peers/setup.sh")

    f = ibo.TestFunction("rosenbrock", dim=args.d)
    rng = np.random.default_rng(0)
    lower = np.array([b[0] for b in f.bounds])
    upper = np.array([b[1] for b in f.bounds])
    points = lower + (upper - lower) * rng.random((args.n, args.d))
    values = [f(p) for p in points]
    # "cold": n points told at once, so the ask makes a full hyperparameter fit (restarts), as
    # the first ask after loading data does. "warm": the ask of a running loop, after an ask
    # at n - 1 (the fit is warm-started from the last one, as on most asks).
    cold = ibo.Optimizer(f.bounds, direction="minimize", seed=0)
    for p, v in zip(points, values):
        cold.tell(p, v)
    warm = ibo.Optimizer(f.bounds, direction="minimize", seed=0)
    for p, v in zip(points[:-1], values[:-1]):
        warm.tell(p, v)
    warm.abandon(warm.ask())  # not evaluated: no point stays pending
    warm.tell(points[-1], values[-1])
    states = {"cold": cold.state(), "warm": warm.state()}

    rust = {kind: [] for kind in states}
    python = {kind: [] for kind in states}
    for _ in range(args.rounds):
        for kind, state in states.items():
            out = subprocess.run([str(tool), "time", str(args.per_round)], input=state,
                                 capture_output=True, text=True, check=True)
            rust[kind] += json.loads(out.stdout)["seconds"]
            loaded = ibo.Optimizer.from_state(state)
            for _ in range(args.per_round):
                fresh = copy.copy(loaded)
                start = time.perf_counter()
                fresh.ask()
                python[kind].append(time.perf_counter() - start)

    optuna_times = []
    optuna_version = None
    if args.optuna_asks > 0:
        import optuna
        import torch

        torch.set_num_threads(1)
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        optuna_version = optuna.__version__
        distributions = {
            f"x{i}": optuna.distributions.FloatDistribution(lower[i], upper[i])
            for i in range(args.d)
        }
        study = optuna.create_study(sampler=optuna.samplers.GPSampler(seed=0))
        study.add_trials([
            optuna.trial.create_trial(
                params={f"x{i}": float(p[i]) for i in range(args.d)},
                distributions=distributions, value=float(v))
            for p, v in zip(points, values)
        ])
        for _ in range(args.optuna_asks):
            start = time.perf_counter()
            trial = study.ask()
            for name, distribution in distributions.items():
                trial.suggest_float(name, distribution.low, distribution.high)
            optuna_times.append(time.perf_counter() - start)
            study.tell(trial, state=optuna.trial.TrialState.FAIL)  # keep n complete trials

    def ms(values):
        return statistics.median(values) * 1e3

    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}, ibo {ibo.__version__}"
          + (f", Optuna {optuna_version}, torch {torch.__version__}" if optuna_version else ""))
    print(f"ask at n = {args.n}, d = {args.d} (Rosenbrock-{args.d} values at uniform points)")
    for kind in states:
        r, p = rust[kind], python[kind]
        print(f"  {kind}: Rust median {ms(r):8.2f} ms (max {max(r)*1e3:7.2f}), "
              f"Python median {ms(p):8.2f} ms (max {max(p)*1e3:7.2f}), "
              f"binding overhead {100 * (ms(p) / ms(r) - 1):+.1f} %  ({len(r)} asks each)")
    if optuna_times:
        later = optuna_times[1:]
        print(f"  Optuna GPSampler: first ask {optuna_times[0]*1e3:8.2f} ms, later asks median "
              f"{ms(later):8.2f} ms (max {max(later)*1e3:7.2f}; {len(later)} asks)")
        print(f"  GPSampler later asks / ibo warm ask: {ms(later) / ms(python['warm']):.1f}x; "
              f"GPSampler first ask / ibo cold ask: {optuna_times[0] / statistics.median(python['cold']):.1f}x")
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(
            {"n": args.n, "d": args.d, "rust": rust, "python": python, "optuna": optuna_times}))


if __name__ == "__main__":
    main()
