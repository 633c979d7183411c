"""Four episodes at once: an InteractiveSession feeding a pool of workers (four robots, or four
simulator processes) while the decision maker is asked between them.

Each worker runs one CartPole episode at a time; the session hands out a new point
as soon as a worker is free (`next_concurrent_step`), counting the episodes still running as
pending, and takes the returns in the order they come back (`tell(y, x=...)`). A query goes to
the DM while the other episodes keep running; its answer applies to every later point.
A worker that fails has its point abandoned (`abandon(x)`), and the run goes on.

    python examples/python/parallel.py [--workers 4] [--budget 40]
"""

import argparse
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait

import ibo


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--workers", type=int, default=4)
    parser.add_argument("--budget", type=int, default=40)
    args = parser.parse_args()

    task = ibo.Task("cartpole")
    session = ibo.InteractiveSession(task.bounds, names=task.names, mode="mixture",
                                     metric=ibo.Metric.regular(every=10), seed=1)
    dm = ibo.SimulatedDecisionMaker(task.x_ref, task, seed=1)

    def episode(x, seed):  # your robot or simulator
        return task.evaluate(x, seed)

    running = {}  # future -> point
    with ThreadPoolExecutor(max_workers=args.workers) as pool:
        started = 0
        while session.episode < args.budget:
            while len(running) < args.workers and session.episode + len(running) < args.budget:
                step = session.next_concurrent_step()
                if isinstance(step, ibo.Query):  # the DM answers while the others run
                    x = session.answer(dm(step))
                    if x is None:  # skipped: this episode's BO point
                        x = session.next_step().x
                else:
                    x = step.x
                running[pool.submit(episode, x, started)] = x
                started += 1
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in done:
                x = running.pop(future)
                try:
                    y = future.result()
                except Exception as error:  # the worker failed: give its point up
                    print(f"episode at {x} failed ({error}); abandoned")
                    session.abandon(x)
                else:
                    session.tell(y, x=x)
    x_best, best_return = session.best
    sources = "".join(s[0] for s in session.sources)  # i(nit), b(o), d(m) in the order told
    print(f"best return {best_return:.1f} after {session.episode} episodes on {args.workers} "
          f"workers, {session.interactions} answered queries, sources {sources}")


if __name__ == "__main__":
    main()
