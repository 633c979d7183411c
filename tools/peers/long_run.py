"""The whole run of ibo and of Optuna's GPSampler on one suite function (issue 11's speed
criterion: Rosenbrock-15, 500 evaluations), in one process, one after the other, from the
same initial design and noise draws: total seconds, the median and the largest single ask,
and the ratios. Pause other work on the machine first.

    tools/peers/.venv/bin/python tools/peers/long_run.py [--function rosenbrock15] [--budget 500] [--seed 0]
"""

import argparse
import pathlib
import statistics
import sys
import time

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import run  # noqa: E402  (sets one thread per process)
import suite  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--function", default="rosenbrock15")
    parser.add_argument("--budget", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    f = suite.by_key(args.function)
    points = run.design(f, args.seed)
    results = {}
    for tool in ("ibo", "optuna"):
        rec = run.Recorder(f)
        started = time.perf_counter()
        run.RUNNERS[tool](f, args.seed, args.budget, points, suite.Objective(f, args.seed), rec)
        total = time.perf_counter() - started
        asks = rec.ask_seconds
        results[tool] = (total, statistics.median(asks), max(asks), rec.values[-1] - f.minimum)
        print(f"{tool:7s} {args.budget} evaluations of {f.key}: {total:8.1f} s in all, ask median "
              f"{1e3 * statistics.median(asks):8.1f} ms, largest {1e3 * max(asks):8.1f} ms, "
              f"final regret {results[tool][3]:.4g}", flush=True)
    (ti, mi, xi, _), (to, mo, xo, _) = results["ibo"], results["optuna"]
    print(f"Optuna / ibo: whole run {to / ti:.1f}x, median ask {mo / mi:.1f}x, largest ask {xo / xi:.1f}x")
    print(f"versions: {run.versions()}")


if __name__ == "__main__":
    main()
