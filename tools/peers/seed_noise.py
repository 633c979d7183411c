"""Usage: tools/peers/.venv/bin/python tools/peers/seed_noise.py

How often two independent sets of 10 seeds of *sequential* ibo differ by more than 1.3x in
median regret at 30/60/100 evaluations, per peer-suite function: the noise floor of the
per-function 1.3 criterion. Seeds 0-9 are the committed records, seeds 10-19 are run here."""
import json, sys, pathlib
import numpy as np
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import run, suite, batch  # noqa
counts = {b: 0 for b in suite.BUDGETS}
print(f"{'function':24s} " + " ".join(f"{b:>7d}" for b in suite.BUDGETS))
ratios = {b: [] for b in suite.BUDGETS}
for f in suite.SUITE:
    seq = [json.loads(run.path_of("ibo", f.key, s).read_text())["regret"] for s in range(10)]
    other = []
    for seed in range(10, 20):
        r = batch.Run(f, seed, "believer")
        while len(r.opt) < max(suite.BUDGETS):
            r.tell(r.opt.ask())
        other.append(r.regret)
    row = []
    for b in suite.BUDGETS:
        a = np.median([x[b - 1] for x in other]); s = np.median([x[b - 1] for x in seq])
        ratio = a / s if s > 0 else (1.0 if a == 0 else np.inf)
        ratios[b].append(ratio); row.append(ratio)
        counts[b] += ratio <= 1.3
    print(f"{f.key:24s} " + " ".join(f"{v:7.2f}" for v in row), flush=True)
for b in suite.BUDGETS:
    r = np.array(ratios[b])
    print(f"budget {b}: geometric mean {np.exp(np.mean(np.log(r))):.3f}, median {np.median(r):.3f}, {counts[b]}/22 within 1.3")
