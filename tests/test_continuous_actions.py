"""env.actions=continuous: an angular velocity per robot instead of an index, in every env the task serves;
env.actions=twist: the linear velocity too."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from torchrl.envs.utils import check_env_specs

import tb3rl
from tb3rl.envs.config import EnvConfig, env_config_from
from tb3rl.envs.nav_env import make_env
from tb3rl.envs.task import NavTask
from tb3rl.errors import ConfigError
from tb3rl.worlds import load_world

from .helpers import compose_run, make_world

CONTINUOUS = EnvConfig(actions="continuous")


def _task(config: EnvConfig, world: object = None, seed: int = 4) -> NavTask:
    task = NavTask(world or load_world("robotis_stage3"), config, num_envs=3, seed=seed)
    task.reset()
    return task


def test_a_continuous_command_drives_as_the_discrete_action_of_the_same_velocity() -> None:
    """Noise on, turning cylinders, episodes ending: 40 steps of -0.75/0/+0.75 rad/s as numbers and as indices."""
    discrete, continuous = _task(EnvConfig()), _task(CONTINUOUS)
    indices = torch.randint(1, 4, (40, 3), generator=torch.Generator().manual_seed(0))  # the actions -0.75, 0, 0.75
    for index in indices:
        a = discrete.step(index)
        b = continuous.step(torch.tensor(EnvConfig().angular_velocities)[index][:, None])
        assert torch.equal(a.observation, b.observation) and torch.equal(a.pose, b.pose)
        ended = a.terminated | a.truncated
        discrete.reset(ended), continuous.reset(ended)


@pytest.mark.parametrize(
    ("actions", "command", "radius"),
    [("continuous", [0.5], 0.3), ("twist", [0.2, 0.5], 0.4), ("twist", [0.05, 0.5], 0.1)],
)
def test_a_constant_command_drives_a_circle_of_radius_v_over_omega(
    actions: str, command: list[float], radius: float
) -> None:
    """0.5 rad/s (no discrete action has it) at 0.15 m/s (a twist: at its own linear velocity) from (0, 0)
    heading +x in an open arena, wheels at the largest acceleration the schema allows: every pose lies v / omega
    from (0, v / omega), over a whole turn."""
    open_world = make_world([], goal_region={"x": [8.0, 9.0], "y": [8.0, 9.0]}, test_goals=[[9.0, 9.0]])
    config = EnvConfig(actions=actions, lidar_noise_std=0.0, max_wheel_acceleration=1000.0, max_steps=100)
    task = _task(config, open_world)
    commands = torch.tensor([command] * 3)
    poses = [task.step(commands).pose[0].double() for _ in range(round(2 * math.pi / 0.5 / 0.2))]
    for pose in poses:
        assert math.hypot(pose[0], pose[1] - radius) == pytest.approx(radius, rel=0.01)  # 20 ms Euler substeps
    assert max(math.hypot(p[0], p[1]) for p in poses) == pytest.approx(2 * radius, rel=0.01)  # across the circle


def test_commands_beyond_the_range_are_clipped_and_non_numbers_refused() -> None:
    a, b = _task(CONTINUOUS), _task(CONTINUOUS)
    for _ in range(5):
        assert torch.equal(a.step(torch.tensor([9.0, -9.0, 1.5])).pose, b.step(torch.tensor([1.5, -1.5, 1.5])).pose)
    with pytest.raises(ValueError, match=r"^action: a continuous action is not a finite number") as error:
        a.step(torch.tensor([0.0, math.nan, 0.0]))
    with pytest.raises(ValueError, match=r"^action: shape \[2\], expected \[3\] or \[3, 1\]"):
        a.step(torch.tensor([0.0, 0.0]))
    assert "\n" not in str(error.value)


def test_a_twist_beyond_its_ranges_is_clipped_to_forward_and_the_robots_limit() -> None:
    config = EnvConfig(actions="twist")
    a, b = _task(config), _task(config)
    for _ in range(5):
        wild = a.step(torch.tensor([[0.5, 9.0], [-0.1, -9.0], [0.1, 0.0]])).pose
        assert torch.equal(wild, b.step(torch.tensor([[0.22, 1.5], [0.0, -1.5], [0.1, 0.0]])).pose)
    with pytest.raises(ValueError, match=r"^action: shape \[3\], expected \[3, 2\]$"):
        a.step(torch.tensor([0.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match=r"not a finite number \(expected \[m/s, rad/s\]\)$"):
        a.step(torch.tensor([[math.inf, 0.0]] * 3))


def test_the_torchrl_and_gymnasium_envs_expose_a_twists_ranges() -> None:
    env = make_env("robotis_stage3", num_envs=2, actions="twist")
    space = env.action_spec.space
    assert torch.equal(space.high, torch.tensor([[0.22, 1.5]] * 2)) and space.low.tolist() == [[0.0, -1.5]] * 2
    check_env_specs(env)
    gym_env = gym.make(tb3rl.GYM_ID, world="robotis_stage3", actions="twist")
    check_env(gym_env.unwrapped, skip_render_check=True)
    assert gym_env.action_space == gym.spaces.Box(np.float32([0.0, -1.5]), np.float32([0.22, 1.5]), dtype=np.float32)
    gym_env.reset(seed=0)
    with pytest.raises(ValueError, match="is not in the action space"):
        gym_env.step(np.array([-0.1, 0.0], np.float32))  # backwards: outside the space
    vector = gym.make_vec(tb3rl.GYM_ID, num_envs=3, vectorization_mode="vector_entry_point", actions="twist")
    vector.reset(seed=1)
    observation, *_ = vector.step(np.full((3, 2), 0.1, np.float32))
    assert observation.shape == (3, 26)
    with pytest.raises(ValueError, match="are not in the action space"):
        vector.step(np.full((3, 1), 0.1, np.float32))


def test_the_torchrl_and_gymnasium_envs_expose_the_range() -> None:
    env = make_env("robotis_stage3", num_envs=2, actions="continuous")
    spec = env.action_spec
    assert spec.shape == (2, 1) and spec.space.low.tolist() == [[-1.5]] * 2 and spec.space.high.tolist() == [[1.5]] * 2
    check_env_specs(env)
    gym_env = gym.make(tb3rl.GYM_ID, world="robotis_stage3", actions="continuous")
    check_env(gym_env.unwrapped, skip_render_check=True)
    assert gym_env.action_space == gym.spaces.Box(-1.5, 1.5, (1,), np.float32)
    gym_env.reset(seed=0)
    with pytest.raises(ValueError, match="is not in the action space"):
        gym_env.step(np.array([2.0], np.float32))  # Gymnasium's contract: outside the space is refused
    vector = gym.make_vec(tb3rl.GYM_ID, num_envs=3, vectorization_mode="vector_entry_point", actions="continuous")
    vector.reset(seed=1)
    observation, *_ = vector.step(np.full((3, 1), 0.5, np.float32))
    assert observation.shape == (3, 26)
    with pytest.raises(ValueError, match="are not in the action space"):
        vector.step(np.array([0, 1, 2]))


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (
            ["env.actions=sideways"],
            r"env.actions: unknown 'sideways' \(expected one of \['discrete', 'continuous', 'twist'\]\)",
        ),
        (
            ["env.actions=continuous"],
            r"env.actions: 'continuous' needs an actor-critic algorithm \(algo=sac, td3 or ddpg\); algo 'ddqn' takes",
        ),
    ],
)
def test_a_run_config_refuses_what_no_algorithm_here_trains(overrides: list[str], message: str) -> None:
    from tb3rl.config import check_run_config

    cfg = compose_run(overrides)
    with pytest.raises(ConfigError, match=message) as error:
        check_run_config(cfg) if "continuous" in overrides[0] else env_config_from(cfg)
    assert "\n" not in str(error.value)
