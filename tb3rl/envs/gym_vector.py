"""The batched torch backend as a Gymnasium ``VectorEnv``, the id's vector entry point.

``gym.make_vec("tb3rl/TurtleBot3Nav-v0", num_envs=64, vectorization_mode="vector_entry_point")``
steps all robots in one :class:`~tb3rl.envs.task.NavTask` (no sub-processes, no per-env loop).
Autoreset is Gymnasium 1.x's same-step mode: a robot whose episode ended is reset within that
``step``; the observation returned is its new episode's first, the last one is in
``info["final_obs"]`` (and the step's info in ``info["final_info"]``), masked by ``_final_obs``.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from tb3rl.envs.config import EnvConfig
from tb3rl.envs.gym_env import action_space, observation_space, step_info
from tb3rl.envs.task import NavTask, check_num_envs
from tb3rl.worlds import world_from_config


class TurtleBot3NavVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` TurtleBot3 robots in one world; other kwargs set EnvConfig fields.

    ``max_episode_steps`` (what ``gym.make_vec`` passes from the registration) is the task's idle
    truncation, ``max_steps``; giving both with different values is an error.
    """

    metadata: ClassVar[dict[str, Any]] = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 1,
        world: str = "first",
        max_episode_steps: int | None = None,
        device: str = "cpu",
        **overrides: Any,
    ) -> None:
        check_num_envs(num_envs)  # before any argument below is read
        if max_episode_steps is not None and overrides.setdefault("max_steps", max_episode_steps) != max_episode_steps:
            raise ValueError(
                f"max_episode_steps={max_episode_steps} and max_steps={overrides['max_steps']} differ: "
                "the task's idle truncation is one number"
            )
        self.config = EnvConfig.from_overrides(**overrides)
        self.config.validate()
        self.world = world_from_config(world)
        self.num_envs = num_envs
        self.task = NavTask(self.world, self.config, num_envs=num_envs, device=torch.device(device))
        self.single_observation_space = observation_space(self.config, self.task.num_beams, self.world)
        self.single_action_space = action_space(self.config, self.task.num_actions)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._seeded = False
        self._started = False

    def _checked(self, actions: np.ndarray) -> torch.Tensor:
        """The batch of actions as the task takes it; one outside the action space is an error (2.7 is no
        discrete action, not action 2)."""
        if self.config.continuous:
            shape = (self.num_envs, *self.single_action_space.shape)
            inside = actions.shape == shape and self.action_space.contains(actions.astype(np.float32))
            dtype = torch.float32
        else:
            integers = np.issubdtype(actions.dtype, np.integer)
            inside = (
                actions.shape == (self.num_envs,) and integers and self.action_space.contains(actions.astype(np.int64))
            )
            dtype = torch.int64
        if not inside:
            raise ValueError(f"actions {actions!r} are not in the action space {self.action_space}")
        return torch.as_tensor(actions, dtype=dtype, device=self.task.device)

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Every robot starts a new episode; ``seed`` (an int, or one per robot) seeds goals and noise."""
        super().reset(seed=seed if isinstance(seed, int) or seed is None else None)
        if options:
            raise ValueError(f"reset options: unknown key '{sorted(options)[0]}' (this vector env takes none)")
        if isinstance(seed, list) and len(seed) != self.num_envs:
            raise ValueError(f"seed: expected one seed per environment ({self.num_envs}), got {len(seed)}")
        if seed is not None or not self._seeded:
            self.task.seed(seed if seed is not None else int(self.np_random.integers(2**31)))
            self._seeded = True
        result = self.task.reset()
        self._started = True
        return result.observation.cpu().numpy(), self._info(step_info(result))

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self._started:
            raise RuntimeError("step() before reset(): call reset() first")
        result = self.task.step(self._checked(np.asarray(actions)))
        values = step_info(result)
        info = self._info(values)
        ended = (result.terminated | result.truncated).cpu().numpy()
        observation = result.observation.cpu().numpy()
        terminated, truncated = result.terminated.cpu().numpy(), result.truncated.cpu().numpy()
        reward = result.reward.cpu().numpy().astype(np.float32)
        if ended.any():
            final = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(ended):
                final[i] = observation[i].copy()
            info["final_obs"], info["_final_obs"] = final, ended
            info["final_info"] = {**values, **{f"_{key}": ended for key in values}}  # the ended episodes' last step
            info["_final_info"] = ended
            observation = self.task.reset(mask=torch.as_tensor(ended, device=self.task.device)).observation
            observation = observation.cpu().numpy()
        return observation, reward, terminated, truncated, info

    def _info(self, values: dict[str, np.ndarray]) -> dict[str, Any]:
        """Gymnasium's vector info layout: each key with a ``_key`` mask (every robot has every key)."""
        present = np.ones(self.num_envs, dtype=bool)
        return {**values, **{f"_{key}": present for key in values}}
