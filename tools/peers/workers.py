"""Wall time of `ibo optimize --objective-cmd CMD --workers N` against one worker (issue 15).

The objective command (tools/peers/objective_cmd.py) evaluates a function of the peer suite and
sleeps a fixed time per evaluation (default 0.2 s), as a simulator or a robot would take. For each
function, the same run (budget 60, seed 0, ibo's default settings) is timed with 1 and with N
workers, one after the other on this machine; the speed-up is the ratio of the wall times. Also
prints whether the 60 points of the run with N workers are distinct.

    tools/peers/.venv/bin/python tools/peers/workers.py [--workers 4] [--sleep 0.2] [--budget 60]
"""

import argparse
import json
import pathlib
import subprocess
import sys
import time

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent.parent
FUNCTIONS = ["branin", "hartmann6", "ackley10", "rosenbrock15"]


def timed(binary, key, workers, sleep, budget):
    f = suite_by_key(key)
    bounds = ",".join(f"{lo}:{hi}" for lo, hi in f.bounds())
    command = f"{sys.executable} {HERE / 'objective_cmd.py'} --function {key} --sleep {sleep}"
    start = time.perf_counter()
    out = subprocess.run(
        [str(binary), "optimize", "--objective-cmd", command, "--bounds", bounds, "--minimize",
         "--budget", str(budget), "--workers", str(workers), "--json", "--seed", "0"],
        check=True, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    lines = [json.loads(line) for line in out.stdout.splitlines()]
    points = [tuple(line["x"]) for line in lines if "iteration" in line]
    assert len(points) == budget, out.stderr
    return seconds, len(set(points)) == len(points)


def suite_by_key(key):
    sys.path.insert(0, str(HERE))
    import suite
    return suite.by_key(key)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--workers", type=int, default=4)
    parser.add_argument("--sleep", type=float, default=0.2)
    parser.add_argument("--budget", type=int, default=60)
    parser.add_argument("--binary", default=str(ROOT / "target" / "release" / "ibo"))
    args = parser.parse_args()
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                            capture_output=True, text=True).stdout.strip()
    print(f"ibo at {commit}: {args.budget} evaluations of {args.sleep} s each, wall time with 1 and "
          f"{args.workers} workers")
    print(f"{'function':16s} {'1 worker s':>11s} {f'{args.workers} workers s':>11s} {'speed-up':>9s} distinct")
    ratios = []
    for key in FUNCTIONS:
        one, _ = timed(args.binary, key, 1, args.sleep, args.budget)
        many, distinct = timed(args.binary, key, args.workers, args.sleep, args.budget)
        ratios.append(one / many)
        print(f"{key:16s} {one:11.2f} {many:11.2f} {one / many:9.2f} {distinct}", flush=True)
    print(f"smallest speed-up {min(ratios):.2f}; ideal {args.workers} (the asks run one at a time)")


if __name__ == "__main__":
    main()
