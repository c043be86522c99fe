"""``tb3rl/TurtleBot3Nav-v0``: the same task as a standard single-robot Gymnasium environment."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch

from tb3rl import robot
from tb3rl.envs.config import EnvConfig
from tb3rl.envs.render import render_frame
from tb3rl.envs.task import NavTask, check_seed
from tb3rl.errors import shown
from tb3rl.worlds import World, world_from_config


def observation_space(config: EnvConfig, num_beams: int, world: World) -> gym.spaces.Box:
    """Ranges lie between the substitutes and the sensor limits; heading in [-pi, pi]; distance
    at most the arena diagonal (rounded up); a scan difference within the ranges' span; one box per frame."""
    values = [config.lidar_range_min, config.lidar_range_max]
    values += [v for v in (config.lidar_beyond_range_value, config.lidar_below_range_value) if v is not None]
    diagonal = math.hypot(world.arena.x[1] - world.arena.x[0], world.arena.y[1] - world.arena.y[0])
    low = [min(values)] * num_beams + [-math.pi, 0.0]
    high = [max(values)] * num_beams + [math.pi, math.ceil(diagonal)]
    history = config.history
    low, high = low * history.frames, high * history.frames
    if history.scan_difference:
        span = max(values) - min(values)
        low, high = [-span] * num_beams + low, [span] * num_beams + high
    return gym.spaces.Box(np.array(low, dtype=np.float32), np.array(high, dtype=np.float32), dtype=np.float32)


def action_space(config: EnvConfig, num_actions: int) -> gym.spaces.Space:
    """An index into the angular velocities, or (env.actions=continuous) an angular velocity in their range
    (twist: [linear, angular]);
    Gymnasium's contract: a step outside the space is refused (the TorchRL env clips)."""
    if config.continuous:
        low, high = (np.array(b, dtype=np.float32) for b in config.command_bounds)
        return gym.spaces.Box(low, high, dtype=np.float32)
    return gym.spaces.Discrete(num_actions)


def step_info(result: Any) -> dict[str, np.ndarray]:
    """A step's info for every robot of a task (a StepResult), as arrays (``is_success``: the name
    Stable-Baselines3's callbacks read)."""
    return {
        "is_success": result.success.cpu().numpy(),
        "collision": result.collision.cpu().numpy(),
        "sim_time": result.sim_time.cpu().numpy(),
        "pose": result.pose.cpu().numpy(),
    }


class TurtleBot3NavEnv(gym.Env):
    """One TurtleBot3 Burger; ``world`` is a name or YAML path, other kwargs set EnvConfig fields.

    ``reset(options={"pose": (x, y, yaw), "goal": (gx, gy)})`` places the robot and the goal.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 5}

    def __init__(self, world: str = "first", render_mode: str | None = None, **overrides: Any) -> None:
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode: {shown(render_mode)} is not supported (expected None or 'rgb_array')")
        self.config = EnvConfig.from_overrides(**overrides)
        self.world = world_from_config(world)
        self.task = NavTask(self.world, self.config, num_envs=1)
        self.render_mode = render_mode
        self.observation_space = observation_space(self.config, self.task.num_beams, self.world)
        self.action_space = action_space(self.config, self.task.num_actions)
        self._seeded = False
        self._ended = True  # no episode until reset

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        check_seed(seed)  # before anything changes: a refused reset leaves the env as it was
        options = options or {}
        if not isinstance(options, Mapping):
            raise ValueError(f"reset options: expected a mapping of 'pose' and 'goal', got {type(options).__name__}")
        unknown = set(options) - {"pose", "goal"}
        if unknown:
            raise ValueError(f"reset options: unknown key '{sorted(unknown)[0]}' (expected 'pose' or 'goal')")
        poses = self._free_point("pose", options["pose"], 3) if "pose" in options else None
        goals = self._free_point("goal", options["goal"], 2) if "goal" in options else None
        super().reset(seed=seed)
        if seed is not None or not self._seeded:
            self.task.seed(seed if seed is not None else int(self.np_random.integers(2**31)))
            self._seeded = True
        result = self.task.reset(poses=poses, goals=goals)
        self._ended = False
        return result.observation[0].numpy(), self._info(result)

    def _free_point(self, name: str, value: Any, size: int) -> torch.Tensor:
        """A pose (x, y, yaw) or goal (x, y) of finite numbers inside the arena; a pose also clear of obstacles."""
        try:
            point = torch.as_tensor(np.asarray(value, dtype=np.float64).reshape(-1))
        except (TypeError, ValueError):
            point = None
        if point is None or point.numel() != size or not bool(torch.isfinite(point).all()):
            raise ValueError(f"reset options: {name} {value!r} is not {size} finite numbers")
        xy = (float(point[0]), float(point[1]))
        if not self.world.arena.contains(xy):
            raise ValueError(f"reset options: {name} {list(xy)} is outside the arena {self.world.arena}")
        clearance = float(self.task.geometry.clearance_of(xy))
        if name == "pose" and clearance < robot.BODY_RADIUS:
            raise ValueError(f"reset options: pose {list(xy)} puts the robot inside or against an obstacle")
        if clearance <= 0:
            raise ValueError(f"reset options: goal {list(xy)} is inside an obstacle (expected a point in free space)")
        return point[None].to(torch.float32)

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Gymnasium's contract: ``action`` in the action space, and no step after an episode ended
        (terminated or truncated) until ``reset``; both are errors here, naming what was wrong."""
        if isinstance(action, bool) or not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in the action space {self.action_space}")
        if self._ended:
            raise RuntimeError("step() after the episode ended (or before reset()): call reset() first")
        command = torch.as_tensor(action).reshape(1, -1) if self.config.continuous else torch.as_tensor([int(action)])
        result = self.task.step(command)
        self._ended = bool(result.terminated[0] | result.truncated[0])
        return (
            result.observation[0].numpy(),
            float(result.reward[0]),
            bool(result.terminated[0]),
            bool(result.truncated[0]),
            self._info(result),
        )

    @staticmethod
    def _info(result: Any) -> dict[str, Any]:
        values = step_info(result)
        return {
            "is_success": bool(values["is_success"][0]),
            "collision": bool(values["collision"][0]),
            "sim_time": float(values["sim_time"][0]),
            "pose": values["pose"][0].copy(),
        }

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        last = self.task.last
        ranges = self.task.history.current(last.observation[0])[: self.task.num_beams].tolist()
        pose, goal = last.pose[0].tolist(), last.goal[0].tolist()
        clock = float(self.task.sim.obstacle_clock[0]) if self.world.moving else None
        return render_frame(self.world, pose, goal, ranges, goal_radius=self.config.goal_radius, obstacle_time=clock)
