"""ibo.tasks and ibo.gym: the shipped tasks from Python, and their environments as Gymnasium
environments that pass gymnasium's own check_env."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import ibo
import ibo.gym
from ibo import tasks

NAMES = ["cartpole", "reacher", "panda", "cartpole-halton", "reacher-near", "panda-cartesian"]


def test_names():
    assert tasks.names() == NAMES


@pytest.mark.parametrize("name", NAMES)
def test_the_reference_solution_scores_what_the_task_file_claims(name):
    task = tasks.load(name)
    assert len(task.bounds) == task.dim == len(task.names) == task.x_ref.shape[0]
    assert task.evaluate(task.x_ref, seed=task.reference_seed) == pytest.approx(
        task.reference_return, rel=1e-12, abs=1e-9)
    assert task.description


@pytest.mark.parametrize("name", NAMES)
def test_a_rollout_is_consistent(name):
    task = tasks.load(name)
    trace = task.rollout(task.x_ref, seed=3)
    steps = trace["rewards"].shape[0]
    assert trace["states"].shape == (steps + 1, len(trace["state_names"]))
    assert trace["actions"].shape == (steps, len(trace["action_names"]))
    assert trace["episode_returns"][0] == pytest.approx(trace["rewards"].sum(), abs=1e-9)
    assert trace["return"] == pytest.approx(task.evaluate(task.x_ref, seed=3), abs=1e-12)
    if trace["effector"] is not None:
        assert trace["effector"].shape == (steps + 1, 2)


@pytest.mark.parametrize("name", NAMES)
def test_gymnasium_check_env_passes(name):
    env = ibo.gym.make(name)
    check_env(env, skip_render_check=True)
    assert isinstance(env, gymnasium.Env)


@pytest.mark.parametrize("name", NAMES)
def test_the_gym_environment_replays_a_task_rollout(name):
    """The actions of a task's rollout, stepped through the Gymnasium environment reset with the
    same seed, give the same rewards: it is the same simulator. Every shipped task runs one
    episode per evaluation, from the start state of the evaluation's seed."""
    task = tasks.load(name)
    env = ibo.gym.make(name)
    trace = task.rollout(task.x_ref, seed=5)
    assert len(trace["episode_returns"]) == 1
    env.reset(seed=5)
    rewards = []
    for action in trace["actions"]:
        a = int(round(action[0])) if env._env.discrete else action
        _, reward, terminated, truncated, _ = env.step(a)
        rewards.append(reward)
        if terminated or truncated:
            break
    assert np.allclose(rewards, trace["rewards"], rtol=0, atol=1e-12)


def test_an_environment_step_by_step():
    env = ibo.Task("reacher").environment()
    first = env.reset(0)
    assert first.shape == (len(env.observation_names),)
    assert np.array_equal(env.reset(0), first)
    observation, reward, terminated, truncated = env.step(np.zeros(len(env.action_names)))
    assert observation.shape == first.shape and isinstance(reward, float)
    assert env.max_steps > 0 and env.dt > 0
    assert len(env.action_minimum) == len(env.action_maximum) == len(env.action_names)


def test_stepping_past_the_end_raises():
    env = ibo.Task("cartpole").environment()
    env.reset(1)
    for _ in range(env.max_steps):
        _, _, terminated, truncated = env.step([0.0])  # always push left: the pole falls
        if terminated or truncated:
            break
    assert terminated or truncated
    with pytest.raises(ibo.IboError, match="reset"):
        env.step([0.0])


def test_every_episode_seed_gives_its_start_state():
    """Episode seeds are u64, so about half are 2**63 or more: those give the task's start state
    too (they gave a random one), and a seed no episode can have is refused."""
    big = 11237355465649141875
    env = ibo.gym.make("cartpole")
    observation, info = env.reset(seed=big)
    assert info["start_seed"] == big
    assert np.array_equal(observation, ibo.Task("cartpole").environment().reset(big))
    for bad in (-1, 2**64):
        with pytest.raises(ValueError, match="not an episode seed"):
            env.reset(seed=bad)
    _, info = env.reset()
    assert 0 <= info["start_seed"] < 2**64


def test_every_shipped_task_has_a_gymnasium_id():
    """gymnasium.make works for every task ibo.gym.make knows (the three calibrated ones had no
    id)."""
    assert sorted(ibo.gym.IDS) == sorted(NAMES)
    for name, gym_id in ibo.gym.IDS.items():
        env = gymnasium.make(gym_id)
        assert env.unwrapped.task.name == name
        env.close()
