"""Reference values for crates/ibo-experiments/src/stats.rs (t quantiles, t CDF, Welch's
t-test, Mann-Whitney U), computed with scipy.

Usage (from the repository root):
    .venv/bin/python tools/reference/experiment_stats_fixture.py
writes crates/ibo-experiments/tests/fixtures/stats.json (pass --out PATH to write elsewhere).
"""
import argparse
import json
import sys

import numpy as np
import scipy
from scipy import stats

# Samples shaped like final returns: a ceiling with ties (CartPole's 500), skew, negatives.
SAMPLES = {
    "ceiling_a": [500, 500, 500, 212, 500, 347, 500, 500, 133, 500, 500, 498, 500],
    "ceiling_b": [171, 500, 96, 240, 500, 88, 300, 500, 64, 127, 500, 210],
    "reacher_a": [-14.2, -13.9, -20.5, -15.0, -13.1, -19.8, -14.6, -16.3, -13.8, -14.0],
    "reacher_b": [-21.0, -18.4, -25.2, -14.9, -30.1, -19.9, -22.7, -17.3, -16.8, -24.4, -20.0],
    "small_a": [1.0, 2.0, 3.0, 4.0],
    "small_b": [2.5, 3.5, 6.0, 8.0, 9.5],
}
PAIRS = [("ceiling_a", "ceiling_b"), ("reacher_a", "reacher_b"), ("small_a", "small_b"),
         ("ceiling_b", "ceiling_a")]


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", default="crates/ibo-experiments/tests/fixtures/stats.json")
    args = parser.parse_args()
    t_quantiles = [
        {"p": p, "df": df, "value": float(stats.t.ppf(p, df))}
        for p in (0.975, 0.995, 0.9)
        for df in (1, 2, 3, 4, 9, 24, 30, 31, 100, 2.5, 17.3)
    ]
    t_cdf = [
        {"t": t, "df": df, "value": float(stats.t.cdf(t, df))}
        for t in (-4.0, -1.3, 0.2, 2.1, 6.0)
        for df in (1, 3.7, 12, 60)
    ]
    tests = []
    for a_name, b_name in PAIRS:
        a, b = np.array(SAMPLES[a_name], float), np.array(SAMPLES[b_name], float)
        welch = stats.ttest_ind(a, b, equal_var=False)
        mwu = stats.mannwhitneyu(a, b, alternative="two-sided", method="asymptotic",
                                 use_continuity=True)
        tests.append({
            "a": a.tolist(), "b": b.tolist(),
            "welch_t": float(welch.statistic), "welch_p": float(welch.pvalue),
            "mwu_u": float(mwu.statistic), "mwu_p": float(mwu.pvalue),
            "mean_a": float(a.mean()), "sd_a": float(a.std(ddof=1)),
            "ci_half_width_a": float(stats.t.ppf(0.975, len(a) - 1) * a.std(ddof=1)
                                     / np.sqrt(len(a))),
            "median_a": float(np.median(a)),
        })
    out = {
        "source": f"scipy {scipy.__version__}, numpy {np.__version__}, Python "
                  f"{sys.version.split()[0]}: tools/reference/experiment_stats_fixture.py",
        "t_quantiles": t_quantiles, "t_cdf": t_cdf, "tests": tests,
    }
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
