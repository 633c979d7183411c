"""Record Gymnasium CartPole-v1 trajectories into a JSON fixture for ibo-envs.

The Rust test `crates/ibo-envs/tests/gymnasium_cartpole.rs` replays every case (start state +
action sequence) through `ibo_envs::CartPole` and compares the states to 1e-12.

Start states are dyadic rationals (exact in binary), so parsing them from JSON is exact on both
sides. States are read from `env.unwrapped.state`, the float64 simulator state, not from the
float32 observation that Gymnasium returns.

Usage (see README.md in this folder):
    python tools/reference/envs/cartpole_fixture.py crates/ibo-envs/tests/fixtures/cartpole_gymnasium.json
"""

import json
import sys

import gymnasium
import numpy as np

INTEGRATORS = ["euler", "semi-implicit euler"]


def balancing_action(state):
    """A linear balancing rule, used only to produce an action sequence that lasts 500 steps."""
    x, x_dot, theta, theta_dot = state
    return 1 if (0.05 * x + 0.2 * x_dot + 3.0 * theta + 0.6 * theta_dot) > 0.0 else 0


def record(integrator, start_state, actions=None, policy=None):
    """One episode: fixed `actions`, or actions chosen online by `policy` (then recorded)."""
    env = gymnasium.make("CartPole-v1")
    env.reset(seed=0)
    env.unwrapped.kinematics_integrator = integrator
    env.unwrapped.state = np.array(start_state, dtype=np.float64)
    states, rewards, applied = [], [], []
    terminated = truncated = False
    step = 0
    while not (terminated or truncated):
        if policy is not None:
            action = policy(env.unwrapped.state)
        elif step < len(actions):
            action = actions[step]
        else:
            break
        _, reward, terminated, truncated, _ = env.step(action)
        states.append([float(v) for v in env.unwrapped.state])
        rewards.append(float(reward))
        applied.append(int(action))
        step += 1
    env.close()
    return {
        "integrator": integrator,
        "start_state": [float(v) for v in start_state],
        "actions": applied,
        "states": states,
        "rewards": rewards,
        "terminated": bool(terminated),
        "truncated": bool(truncated),
    }


def main(path):
    rng = np.random.default_rng(20240601)
    random_actions = [int(a) for a in rng.integers(0, 2, size=200)]
    cases = []
    for integrator in INTEGRATORS:
        # Pushing right forever: the pole falls left, terminates within a few dozen steps.
        cases.append(dict(name="always_right", **record(
            integrator, [0.0078125, -0.015625, 0.03125, 0.0234375], actions=[1] * 500)))
        # Alternating pushes for 120 steps from a tilted start.
        cases.append(dict(name="alternating", **record(
            integrator, [-0.046875, 0.0, -0.0390625, 0.046875], actions=[1, 0] * 60)))
        # A fixed pseudo-random sequence (numpy default_rng(20240601)).
        cases.append(dict(name="random_sequence", **record(
            integrator, [0.0, 0.0, 0.0, 0.0], actions=random_actions)))
        # A closed-loop balancer's actions, recorded: runs to the 500-step time limit.
        cases.append(dict(name="balanced_to_time_limit", **record(
            integrator, [0.01171875, 0.0, -0.0078125, 0.0], policy=balancing_action)))
    fixture = {
        "source": "gymnasium CartPole-v1",
        "gymnasium_version": gymnasium.__version__,
        "numpy_version": np.__version__,
        "script": "tools/reference/envs/cartpole_fixture.py",
        "cases": cases,
    }
    with open(path, "w") as f:
        json.dump(fixture, f, separators=(",", ":"))
        f.write("\n")
    for case in cases:
        print(case["integrator"], case["name"], len(case["actions"]), "steps",
              "terminated" if case["terminated"] else "",
              "truncated" if case["truncated"] else "")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "cartpole_gymnasium.json")
