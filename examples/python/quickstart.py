"""The README's Python quickstart, kept runnable (python/tests/test_examples.py runs it)."""
import ibo

task = ibo.Task("reacher")  # DeepMind Control's reacher-hard, a Gaussian basis over time
session = ibo.InteractiveSession(task.bounds, names=task.names, mode="mixture",
                                 metric=ibo.Metric.regular(every=10))
dm = ibo.SimulatedDecisionMaker(task.x_ref, task)  # or any callable dm(query) -> feedback
episodes = session.run(task, dm, budget=40)
x_best, best_return = session.best
print(f"best return {best_return:.1f} after {len(episodes)} episodes, "
      f"{session.interactions} answered queries")
