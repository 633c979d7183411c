"""Record DeepMind Control `reacher-hard` rollouts (MuJoCo) into a JSON fixture for ibo-envs.

The Rust test `crates/ibo-envs/tests/mujoco_reacher.rs` replays every case (qpos, qvel, target,
action sequence) through `ibo_envs::Reacher` and compares joint angles to 1e-9 rad.

The start state and target are set explicitly inside `physics.reset_context()` after a reset,
so dm_control's numpy-seeded placement plays no part. Inputs are dyadic rationals (exact in
binary) so that JSON parsing is exact on both sides. Actions include values outside the control
range [-1, 1] (MuJoCo clamps them, ctrllimited) and sequences that hold the wrist on its +-160
degree limit.

Usage (see README.md in this folder):
    python tools/reference/envs/reacher_fixture.py crates/ibo-envs/tests/fixtures/reacher_mujoco.json
"""

import importlib.metadata
import json
import sys

import mujoco
import numpy as np
from dm_control import suite

WRIST_LIMIT = np.deg2rad(160.0)


def dyadic(values, denominator=256):
    """Round to multiples of 1/denominator: exact in binary and short in JSON."""
    return [float(round(v * denominator) / denominator) for v in values]


def record(env, qpos, qvel, target, actions):
    env.reset()
    physics = env.physics
    with physics.reset_context():
        physics.data.qpos[:] = qpos
        physics.data.qvel[:] = qvel
        physics.named.model.geom_pos["target", "x"] = target[0]
        physics.named.model.geom_pos["target", "y"] = target[1]
    qpos_out, qvel_out, finger, reached = [], [], [], []
    for action in actions:
        time_step = env.step(np.array(action, dtype=np.float64))
        qpos_out.append([float(v) for v in physics.data.qpos])
        qvel_out.append([float(v) for v in physics.data.qvel])
        finger.append([float(v) for v in physics.named.data.geom_xpos["finger", :2]])
        reached.append(bool(time_step.reward > 0.5))
        if time_step.last():
            break
    on_limit = sum(1 for q in qpos_out if abs(q[1]) > WRIST_LIMIT)
    return {
        "start_qpos": [float(v) for v in qpos],
        "start_qvel": [float(v) for v in qvel],
        "target": [float(v) for v in target],
        "actions": [list(a) for a in actions[: len(qpos_out)]],
        "qpos": qpos_out,
        "qvel": qvel_out,
        "finger": finger,
        "reached": reached,
        "steps_beyond_wrist_limit": on_limit,
    }


def main(path):
    env = suite.load("reacher", "hard", task_kwargs={"random": 0})
    rng = np.random.default_rng(7)
    cases = []

    # Damping only: the arm spins down from an initial velocity.
    cases.append(dict(name="coast", **record(
        env, [0.5, -1.0], [2.0, -3.0], [0.0625, 0.125], [[0.0, 0.0]] * 300)))

    # Full wrist torque (and beyond the control range): the wrist runs into +160 degrees and stays.
    cases.append(dict(name="wrist_into_limit", **record(
        env, [0.0, 2.5], [0.0, 0.0], [-0.125, 0.0625],
        [[0.25, 1.0]] * 100 + [[-0.5, 3.0]] * 100 + [[0.0, -1.0]] * 100)))

    # Out-of-range actions both ways, clamped by ctrlrange.
    cases.append(dict(name="out_of_range", **record(
        env, [-1.5, -2.0], [0.0, 1.0], [0.1, -0.1],
        [[4.0, -7.5]] * 80 + [[-2.0, 2.0]] * 120 + [[1.25, -1.25]] * 100)))

    # A smooth swing over the full episode that hits both wrist limits.
    t = np.arange(1000) * 0.02
    swing = [dyadic([0.8 * np.sin(2.0 * ti), 1.2 * np.sign(np.sin(0.9 * ti))]) for ti in t]
    cases.append(dict(name="swing_full_episode", **record(
        env, [3.0, 0.0], [0.0, 0.0], [0.0, 0.15], swing)))

    # Uniform random actions in [-1.5, 1.5] over the full episode.
    random_actions = [dyadic(a) for a in rng.uniform(-1.5, 1.5, size=(1000, 2))]
    cases.append(dict(name="random_full_episode", **record(
        env, [-2.75, 1.25], [-1.0, 0.5], [-0.0625, -0.1875], random_actions)))

    fixture = {
        "source": "dm_control suite reacher-hard",
        "dm_control_version": importlib.metadata.version("dm_control"),
        "mujoco_version": mujoco.__version__,
        "numpy_version": np.__version__,
        "script": "tools/reference/envs/reacher_fixture.py",
        "timestep": float(env.physics.model.opt.timestep),
        "cases": cases,
    }
    with open(path, "w") as f:
        json.dump(fixture, f, separators=(",", ":"))
        f.write("\n")
    for case in cases:
        print(case["name"], len(case["qpos"]), "steps,", case["steps_beyond_wrist_limit"],
              "beyond the wrist limit,", sum(case["reached"]), "in target")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "reacher_mujoco.json")
