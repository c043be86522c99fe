"""NavEnv (TorchRL) and the Gymnasium entry: specs, seeding, resets, rewards, robustness."""

from __future__ import annotations

import functools
import math

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from tensordict import TensorDictBase
from torchrl.envs.utils import check_env_specs

import tb3rl
from tb3rl.envs.nav_env import NavEnv
from tb3rl.envs.task import NavTask
from tb3rl.errors import ConfigError
from tb3rl.worlds import load_world

from .helpers import make_world


@pytest.mark.parametrize("num_envs", [1, 8])
def test_check_env_specs(backend: str, num_envs: int) -> None:
    check_env_specs(tb3rl.make_env("second", num_envs=num_envs, sim=backend))


def random_rollout(env: NavEnv, steps: int = 60) -> TensorDictBase:
    generator = torch.Generator().manual_seed(0)

    def act(td: TensorDictBase) -> TensorDictBase:
        return td.set("action", torch.randint(0, 5, env.batch_size, generator=generator))

    return env.rollout(steps, act, break_when_any_done=False)


def test_training_env_without_trace_keys_gives_the_same_steps() -> None:
    """The trainer's ``trace_keys=False`` env drops only the evaluation keys, nothing it learns from."""
    world = load_world("second")
    full, lean = (NavEnv(world, num_envs=4, seed=3, trace_keys=keep) for keep in (True, False))
    full_rollout, lean_rollout = random_rollout(full), random_rollout(lean)
    check_env_specs(lean)
    lean_keys = set(lean_rollout.keys(True, True))
    assert set(full_rollout.keys(True, True)) - lean_keys == {
        key for name in NavEnv.TRACE_KEYS for key in (name, ("next", name))
    }
    for key in lean_keys:
        assert torch.equal(full_rollout[key], lean_rollout[key]), key


def test_task_state_dict_continues_the_episodes_in_flight(backend: str) -> None:
    """A checkpoint's task state puts every robot back mid-episode: the next steps are the same
    (to the bit on the torch backend; pymunk keeps solver caches of its own, not saved)."""
    task = NavTask(load_world("second"), tb3rl.EnvConfig(sim=backend), 3, seed=1)
    task.reset()
    actions = torch.randint(0, 5, (30, 3), generator=torch.Generator().manual_seed(2))
    for action in actions[:10]:
        task.step(action)
    saved = task.state_dict()

    def observations() -> torch.Tensor:
        return torch.stack([task.step(action).observation for action in actions[10:]])

    first = observations()
    task.load_state_dict(saved)
    again = observations()
    if backend == "torch":
        assert torch.equal(again, first)
    else:
        assert torch.allclose(again, first, atol=5e-3)


def test_pymunk_robots_handed_over_continue_to_the_bit_where_a_restore_does_not() -> None:
    """A population hands its members' pymunk spaces over as they are (``live_rows``): after contacts, a
    restore from the saved state drifts (the solver's caches), the handed-over robots do not."""
    world, actions = load_world("second"), torch.randint(0, 5, (400, 3), generator=torch.Generator().manual_seed(2))

    def continued(hand_over: bool | None) -> torch.Tensor:
        task = NavTask(world, tb3rl.EnvConfig(sim="pymunk"), 3, seed=1)
        task.reset()
        for action in actions[:150]:
            task.step(action)
        if hand_over is not None:
            fresh = NavTask(world, tb3rl.EnvConfig(sim="pymunk"), 3, seed=1)
            fresh.load_state_dict(task.state_dict())
            if hand_over:
                fresh.sim.adopt_rows([task.sim.live_rows(slice(0, 2)), task.sim.live_rows(slice(2, 3))])
            task = fresh
        return torch.stack([task.step(action).observation for action in actions[150:]])

    uninterrupted = continued(None)
    assert torch.equal(continued(True), uninterrupted)
    assert not torch.equal(continued(False), uninterrupted)  # what the hand-over avoids (the test can fail)


def test_gymnasium_check_env(backend: str) -> None:
    env = gym.make(tb3rl.GYM_ID, world="third", sim=backend, lidar_noise_std=0.0)
    check_env(env.unwrapped, skip_render_check=True)


def test_gymnasium_reset_options_place_robot_and_goal() -> None:
    env = gym.make(tb3rl.GYM_ID, world="first", lidar_noise_std=0.0, render_mode="rgb_array")
    observation, info = env.reset(seed=1, options={"pose": (0.5, 0.0, math.pi / 2), "goal": (0.5, 1.0)})
    assert observation.shape == (26,)
    assert observation[24] == pytest.approx(0.0, abs=1e-6)  # goal straight ahead
    assert observation[25] == pytest.approx(1.0)
    assert info == {
        "is_success": False,
        "collision": False,
        "sim_time": 0.0,
        "pose": pytest.approx(np.array([0.5, 0.0, math.pi / 2])),
    }
    frame = env.render()
    assert frame.shape == (400, 400, 3) and frame.dtype == np.uint8
    with pytest.raises(ValueError, match="unknown key 'target'"):
        env.reset(options={"target": (0, 0)})


def test_gymnasium_rejects_unknown_setting() -> None:
    with pytest.raises(ConfigError, match="unknown environment setting 'lidar_nosie_std'"):
        gym.make(tb3rl.GYM_ID, lidar_nosie_std=0.0)
    # and as the standard TypeError for an unexpected keyword, which wrappers probing options catch
    with pytest.raises(TypeError, match="unexpected keyword argument 'frameskip'"):
        gym.make(tb3rl.GYM_ID, frameskip=4)


def test_registration_carries_the_time_limit() -> None:
    assert gym.spec(tb3rl.GYM_ID).max_episode_steps == tb3rl.EnvConfig().max_steps == 500


def test_torchrl_gymenv_wraps_the_id_alone_and_in_parallel_workers() -> None:
    from torchrl.envs import GymEnv, ParallelEnv

    env = GymEnv(tb3rl.GYM_ID, world="second")
    check_env_specs(env)
    assert env.rollout(4, break_when_any_done=False)["next", "observation"].shape == (4, 26)  # an episode may end early
    # a worker imports the package first through Gymnasium's "module:id" form
    parallel = ParallelEnv(1, functools.partial(GymEnv, f"tb3rl:{tb3rl.GYM_ID}", world="second"))
    try:
        assert parallel.rollout(3, break_when_any_done=False)["next", "observation"].shape == (1, 3, 26)
    finally:
        parallel.close()


def _vector_env(num_envs: int, **kwargs: object) -> gym.vector.VectorEnv:
    return gym.make_vec(tb3rl.GYM_ID, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)


def test_vector_entry_point_steps_the_batched_task_with_same_step_autoreset() -> None:
    env = _vector_env(6, world="second", lidar_noise_std=0.0)
    assert isinstance(env.unwrapped, gym.vector.VectorEnv) and env.metadata["autoreset_mode"].value == "SameStep"
    observation, info = env.reset(seed=3)
    assert observation.shape == (6, 26) and env.observation_space.contains(observation) and info["_is_success"].all()
    start = observation.copy()
    ended = 0
    for _ in range(150):
        observation, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(observation) and reward.shape == (6,) and reward.dtype == np.float32
        done = terminated | truncated
        assert (info.get("_final_obs", np.zeros(6, dtype=bool)) == done).all()
        for i in np.flatnonzero(done):  # a new episode from the start pose: the same first lidar scan
            ended += 1
            assert info["final_obs"][i].shape == (26,) and info["final_info"]["_collision"][i]
            assert np.allclose(observation[i, :24], start[i, :24])
            assert not np.allclose(info["final_obs"][i], observation[i])
    assert ended > 0


def test_vector_env_is_deterministic_and_takes_the_time_limit() -> None:
    def run(seed: int) -> list[np.ndarray]:
        env = _vector_env(4, world="first")
        env.action_space.seed(seed)
        out = [env.reset(seed=seed)[0]]
        out += [env.step(env.action_space.sample())[0] for _ in range(40)]
        return out

    assert all(np.array_equal(a, b) for a, b in zip(run(5), run(5), strict=True))
    assert not all(np.array_equal(a, b) for a, b in zip(run(5), run(6), strict=True))
    env = _vector_env(3, max_episode_steps=7)
    assert env.unwrapped.config.max_steps == 7
    env.reset(seed=0)
    for _ in range(7):  # turning on the spot: no goal, no wall, the idle limit ends it
        *_, terminated, truncated, _ = env.step(np.zeros(3, dtype=np.int64))
    assert truncated.all() and not terminated.any()
    with pytest.raises(ValueError, match="max_episode_steps=7 and max_steps=9 differ"):
        _vector_env(3, max_episode_steps=7, max_steps=9)
    with pytest.raises(ValueError, match="not in the action space"):
        env.step(np.full(3, 5))
    with pytest.raises(ValueError, match="not in the action space"):
        env.step(np.full(3, 2.7))


def rollout_actions(seed: int, backend: str = "torch", steps: int = 200) -> torch.Tensor:
    env = tb3rl.make_env("second", num_envs=4, sim=backend, seed=seed)
    generator = torch.Generator().manual_seed(123)
    actions = torch.randint(0, 5, (steps, 4), generator=generator)
    td = env.reset()
    observations = []
    for action in actions:
        td["action"] = action
        _, td = env.step_and_maybe_reset(td)
        observations.append(td["observation"].clone())
    return torch.stack(observations)


def test_same_seed_same_trajectory(backend: str) -> None:
    assert torch.equal(rollout_actions(7, backend), rollout_actions(7, backend))
    assert not torch.equal(rollout_actions(7, backend), rollout_actions(8, backend))


def test_partial_reset_leaves_other_envs_untouched(backend: str) -> None:
    env = tb3rl.make_env("first", num_envs=3, sim=backend)
    td = env.reset()
    for _ in range(5):
        td["action"] = torch.tensor([4, 0, 2])
        td = env.step(td)["next"]
    poses_before = env.task.sim.poses().clone()
    goals_before = env.task.goal.clone()
    steps_before = env.task.steps.clone()
    reset_td = env.reset(td.clone().set("_reset", torch.tensor([[False], [True], [False]])))
    poses_after = env.task.sim.poses()
    assert torch.equal(poses_after[[0, 2]], poses_before[[0, 2]])
    assert torch.equal(env.task.goal[[0, 2]], goals_before[[0, 2]])
    assert env.task.steps.tolist() == [steps_before[0].item(), 0, steps_before[2].item()]
    start = load_world("first").start
    assert poses_after[1].tolist() == pytest.approx([start.x, start.y, start.yaw], abs=1e-6)
    assert torch.equal(reset_td["observation"][[0, 2]], td["observation"][[0, 2]])


def test_reset_observes_only_the_reset_robots_and_matches_a_full_observation(backend: str) -> None:
    task = NavTask(load_world("second"), tb3rl.EnvConfig(sim=backend, lidar_noise_std=0.0), 4, seed=0)
    task.reset()
    for _ in range(3):
        task.step(torch.tensor([4, 0, 2, 1]))
    before = task.last
    result = task.reset(torch.tensor([False, True, False, True]))
    full = task._observe(torch.zeros(4, dtype=torch.bool))
    for name in ("observation", "pose", "goal", "sim_time"):
        assert torch.equal(getattr(result, name)[[1, 3]], getattr(full, name)[[1, 3]]), name
        assert torch.equal(getattr(result, name)[[0, 2]], getattr(before, name)[[0, 2]]), name
    assert result.sim_time[[1, 3]].tolist() == [0.0, 0.0]


def test_unreachable_goal_clearance_is_a_config_error() -> None:
    # the second world's goal region is 3.3 m wide: no point has 2 m of clearance
    task = NavTask(load_world("second"), tb3rl.EnvConfig(goal_clearance=2.0), 3, seed=0)
    with pytest.raises(ConfigError, match=r"could not sample goals with 2\.0 m clearance"):
        task.reset()


def test_training_goals_lie_in_free_space_with_clearance() -> None:
    for name in ("second", "third"):
        task = NavTask(load_world(name), tb3rl.EnvConfig(), 1, seed=0)
        goals = task.sample_goals(5000)
        region = task.world.goal_region
        assert ((goals[:, 0] >= region.x[0]) & (goals[:, 0] <= region.x[1])).all()
        assert ((goals[:, 1] >= region.y[0]) & (goals[:, 1] <= region.y[1])).all()
        assert (task.geometry.clearance(goals) >= 0.2).all()
        # the region is covered, not just one corner of it
        assert goals[:, 0].std() > 0.8


def test_block_goal_sampling_equals_round_by_round() -> None:
    """Drawing several rejection rounds at once gives the goals and random stream of one round at a time."""
    for name in ("second", "third"):
        task = NavTask(load_world(name), tb3rl.EnvConfig(), 1, seed=4)
        reference = torch.Generator().manual_seed(4)
        for count in (1, 3, 81, 2047, 2048, 4096, 1):
            goals = torch.empty(count, 2)
            pending = torch.arange(count)
            while pending.numel():
                candidates = task._goal_low + task._goal_span * torch.rand(pending.numel(), 2, generator=reference)
                free = task.geometry.clearance(candidates) >= task.config.goal_clearance
                goals[pending[free]] = candidates[free]
                pending = pending[~free]
            assert torch.equal(task.sample_goals(count), goals), (name, count)
            assert torch.equal(task.generator.get_state(), reference.get_state()), (name, count)


def run_until_done(task: NavTask, action: int, limit: int = 1000):
    for _ in range(limit):
        result = task.step(torch.tensor([action]))
        if result.terminated[0] or result.truncated[0]:
            return result
    raise AssertionError("episode never ended")


def test_goal_reward_and_termination(backend: str) -> None:
    task = NavTask(load_world("first"), tb3rl.EnvConfig(sim=backend, lidar_noise_std=0.0), 1)
    task.reset(goals=torch.tensor([[1.0, 0.0]]))
    result = run_until_done(task, action=2)
    assert bool(result.success[0]) and bool(result.terminated[0]) and not bool(result.truncated[0])
    assert result.reward[0].item() == 200.0
    assert result.observation[0, 25] < 0.25
    # about (1 - 0.25) m at 0.15 m/s plus the wheel spin-up
    assert result.sim_time[0].item() == pytest.approx(5.2, abs=0.21)


def test_collision_reward_and_termination(backend: str) -> None:
    task = NavTask(load_world("first"), tb3rl.EnvConfig(sim=backend, lidar_noise_std=0.0), 1)
    task.reset(goals=torch.tensor([[0.0, 1.5]]))
    result = run_until_done(task, action=2)  # straight into the +x wall
    assert bool(result.collision[0]) and bool(result.terminated[0]) and not bool(result.success[0])
    assert result.reward[0].item() == -20.0
    assert result.pose[0, 0] < 1.85 - 0.105 + 1e-3


def test_authors_thresholds_end_episodes_earlier(backend: str) -> None:
    def collision_time(**thresholds: float) -> float:
        task = NavTask(load_world("first"), tb3rl.EnvConfig(sim=backend, lidar_noise_std=0.0, **thresholds), 1)
        task.reset(goals=torch.tensor([[0.0, 1.5]]))
        return run_until_done(task, action=2).sim_time[0].item()

    assert collision_time(collision_distance=0.18) < collision_time(collision_distance=0.12)


def test_idle_episode_is_truncated_not_terminated() -> None:
    task = NavTask(load_world("first"), tb3rl.EnvConfig(lidar_noise_std=0.0, max_steps=500), 1)
    task.reset(goals=torch.tensor([[1.5, 1.5]]))
    result = run_until_done(task, action=4)  # circles on the spot forever
    assert bool(result.truncated[0]) and not bool(result.terminated[0])
    assert result.reward[0].item() == 0.0
    assert task.steps[0].item() == 500
    assert result.sim_time[0].item() == pytest.approx(100.0)


@pytest.mark.parametrize("name", ["first", "second", "third"])
def test_random_action_fuzz(name: str) -> None:
    """34k random steps per world (over 100k in all): finite observations, robots in the arena."""
    env = tb3rl.make_env(name, num_envs=256, seed=3)
    arena = env.world.arena
    td = env.reset()
    generator = torch.Generator().manual_seed(0)
    ended = 0
    for _ in range(134):
        td["action"] = torch.randint(0, 5, (256,), generator=generator)
        stepped, td = env.step_and_maybe_reset(td)
        next_td = stepped["next"]
        assert torch.isfinite(next_td["observation"]).all()
        assert torch.isfinite(next_td["reward"]).all()
        pose = next_td["pose"]
        assert ((pose[:, 0] > arena.x[0]) & (pose[:, 0] < arena.x[1])).all()
        assert ((pose[:, 1] > arena.y[0]) & (pose[:, 1] < arena.y[1])).all()
        assert (env.task.geometry.clearance(pose[:, :2]) > 0).all()  # never inside an obstacle
        ended += int(next_td["done"].sum())
    assert ended > 100  # random driving does crash: the fuzz exercised resets


def test_fixed_goals_drive_evaluation_resets() -> None:
    world = make_world([], half=3.0)
    goals = torch.tensor([[1.0, 0.0], [0.0, 1.0]])
    env = tb3rl.make_env(world, num_envs=2, fixed_goals=goals)
    td = env.reset()
    assert torch.equal(td["goal"], goals)


def test_third_world_goals_keep_clearance_from_the_closer_west_wall() -> None:
    # the goal region starts 0.15 m from the log-consistent west wall (x = 0.1); goals need 0.2 m
    task = NavTask(load_world("third"), tb3rl.EnvConfig(), 1, seed=0)
    goals = task.sample_goals(20000)
    assert (task.geometry.clearance(goals) >= 0.2).all()
    assert goals[:, 0].min() >= 0.3 - 1e-6 and goals[:, 1].max() <= -0.3 + 1e-6
    assert goals[:, 0].min() < 0.32  # sampled right up to the clearance limit, not kept away from it


def test_stable_baselines3_dqn_trains_on_the_id() -> None:
    """SB3's own entry point: its env checker, a short DQN run and a greedy prediction."""
    from stable_baselines3 import DQN
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("tb3rl/TurtleBot3Nav-v0", world="second", max_steps=50, max_episode_steps=50)
    sb3_check_env(env.unwrapped)
    model = DQN("MlpPolicy", env, learning_starts=50, buffer_size=1000, train_freq=4, seed=0, device="cpu")
    model.learn(total_timesteps=200)
    observation, _ = env.reset(seed=1)
    action, _ = model.predict(observation, deterministic=True)
    assert env.action_space.contains(int(action))
    assert model.num_timesteps == 200 and model._n_updates > 0
