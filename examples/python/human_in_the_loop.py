"""Algorithm 1 step by step, with a person at the keyboard as the decision maker.

Every few episodes the session shows the best parameters found so far and asks you to edit
them (shaping) and to mark the ones that look right (preference). Run it:

    python examples/python/human_in_the_loop.py            # you answer at the prompt
    python examples/python/human_in_the_loop.py --simulated # a simulated DM answers

The objective here is a stand-in for a robot: a noisy quadratic bowl whose optimum only
"you" know (it is printed). Replace `robot` with your own rollout function; its exceptions end
the run and nothing recorded is lost (save `session.state()` and load it with
`ibo.InteractiveSession.from_state` to carry on).
"""

import argparse

import numpy as np

import ibo

TARGET = np.array([0.6, -0.3, 0.2])
rng = np.random.default_rng(0)


def robot(x):
    """The return of one episode with parameters x (larger is better), with noise."""
    return float(-np.sum((x - TARGET) ** 2) + 0.01 * rng.normal())


def ask_person(query):
    print(f"\nepisode {query.episode}: best return so far {query.best_return:.4f}")
    edited, preferred = [], []
    for name, value, (low, high) in zip(query.names, query.x_best, query.bounds):
        while True:
            text = input(f"  {name} = {value:+.3f} in [{low}, {high}]; new value (Enter keeps "
                         f"it, append * to prefer): ").strip()
            prefer = text.endswith("*")
            text = text.rstrip("*").strip()
            try:
                new = float(text) if text else float(value)
            except ValueError:
                print(f"  '{text}' is not a number; try again")
                continue
            if low <= new <= high:
                break
            print(f"  {new} is outside [{low}, {high}]; try again")
        edited.append(new)
        preferred.append(prefer)
    return ibo.Mixture(edited, preferred)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--simulated", action="store_true", help="a simulated DM answers")
    parser.add_argument("--budget", type=int, default=30)
    args = parser.parse_args()
    bounds = [(-1.0, 1.0)] * 3
    session = ibo.InteractiveSession(bounds, names=["gain", "offset", "damping"], seed=1,
                                     mode="mixture", metric=ibo.Metric.regular(every=8))
    dm = ibo.SimulatedDecisionMaker(TARGET, bounds) if args.simulated else ask_person
    print(f"(the optimum you know: {TARGET.tolist()})")
    while session.episode < args.budget:
        step = session.next_step()
        if isinstance(step, ibo.Query):
            x = session.answer(dm(step))
            if x is None:
                continue  # skipped: next_step() gives this episode's BO point
        else:
            x = step.x
        session.tell(robot(x))
    x_best, y_best = session.best
    print(f"best {np.round(x_best, 3).tolist()} with return {y_best:.4f}; sources "
          f"{''.join(s[0] for s in session.sources)} (i: design, b: BO, d: yours)")


if __name__ == "__main__":
    main()
