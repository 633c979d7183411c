"""An objective command for `ibo optimize --objective-cmd`: a function of the peer suite (with its
noise, if a noisy variant) that sleeps a fixed time per evaluation.

    python3 tools/peers/objective_cmd.py --function hartmann6 [--sleep 0.2] [--seed 0]
"""

import argparse
import json
import pathlib
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import suite  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--function", required=True)
    parser.add_argument("--sleep", type=float, default=0.2)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    f = suite.by_key(args.function)
    objective = suite.Objective(f, args.seed)
    for line in sys.stdin:
        x = json.loads(line)["x"]
        time.sleep(args.sleep)
        print(json.dumps({"y": float(objective(x))}), flush=True)


if __name__ == "__main__":
    main()
