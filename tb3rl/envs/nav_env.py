"""``NavEnv``: the task as a batched, TensorDict-native TorchRL environment."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from tb3rl.envs.config import EnvConfig
from tb3rl.envs.task import NavTask, StepResult, check_num_envs
from tb3rl.errors import ConfigError
from tb3rl.worlds import World, world_from_config


class NavEnv(EnvBase):
    """``num_envs`` TurtleBot3 robots driving to goals; batch size ``[num_envs]``.

    Per step it emits ``observation`` (the paper's 26 numbers), ``reward``, ``done`` /
    ``terminated`` / ``truncated``, ``success``, and for evaluation and drawing (``trace_keys``)
    ``collision``, ``sim_time``, ``pose`` and ``goal``. Partial resets follow TorchRL's ``"_reset"``
    convention.
    """

    TRACE_KEYS = ("pose", "goal", "sim_time", "collision")

    def __init__(
        self,
        world: World,
        config: EnvConfig | None = None,
        num_envs: int = 1,
        device: torch.device | str = "cpu",
        seed: int | Sequence[int] = 0,
        fixed_goals: torch.Tensor | None = None,
        trace_keys: bool = True,
        check_actions: bool = True,
    ) -> None:
        """``trace_keys=False`` leaves ``TRACE_KEYS`` out of every step: the trainer reads none of
        them, and the collector copies every leaf every step (benchmarks/collector_step.py).
        ``check_actions=False``: the policy is the trainer's own, whose actions are valid indices
        (``NavTask``)."""
        check_num_envs(num_envs)  # before TorchRL builds a batch size of it
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self.trace_keys = trace_keys
        self._emit_restored_episodes = False
        self.config = config or EnvConfig()
        self.task = NavTask(
            world, self.config, num_envs, self.device, seed=seed, fixed_goals=fixed_goals, check_actions=check_actions
        )
        self.world = world
        n = self.batch_size

        def flag() -> Categorical:
            return Categorical(2, shape=(*n, 1), dtype=torch.bool, device=self.device)

        def real(*shape: int) -> Unbounded:
            return Unbounded(shape=(*n, *shape), dtype=torch.float32, device=self.device)

        trace = {"pose": real(3), "goal": real(2), "sim_time": real(1), "collision": flag()}
        self.observation_spec = Composite(
            observation=real(self.task.observation_size),
            success=flag(),
            **(trace if trace_keys else {}),
            shape=n,
            device=self.device,
        )
        if self.config.continuous:  # an angular velocity (rad/s) per robot, or a twist [m/s, rad/s]
            low, high = (torch.tensor(b, dtype=torch.float32).expand(*n, -1) for b in self.config.command_bounds)
            self.action_spec = Bounded(low, high, shape=low.shape, dtype=torch.float32, device=self.device)
        else:
            self.action_spec = Categorical(self.task.num_actions, shape=n, device=self.device)
        self.reward_spec = real(1)
        self.done_spec = Composite(done=flag(), terminated=flag(), truncated=flag(), shape=n, device=self.device)

    def _to_tensordict(self, result: StepResult, with_reward: bool) -> TensorDictBase:
        done = result.terminated | result.truncated
        data: dict[str, Any] = {
            "observation": result.observation,
            "success": result.success[:, None],
            "done": done[:, None],
            "terminated": result.terminated[:, None],
            "truncated": result.truncated[:, None],
        }
        if self.trace_keys:
            data["pose"] = result.pose
            data["goal"] = result.goal
            data["sim_time"] = result.sim_time[:, None]
            data["collision"] = result.collision[:, None]
        if with_reward:
            data["reward"] = result.reward[:, None]
        return TensorDict(data, batch_size=self.batch_size, device=self.device)

    def resume_in_flight(self) -> None:
        """Answer the next full reset with the task's current episodes (restored by the caller)."""
        self._emit_restored_episodes = True

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        mask = None
        # TensorDict refuses `key in td`; membership goes through keys()
        if tensordict is not None and "_reset" in tensordict.keys():  # noqa: SIM118
            mask = tensordict.get("_reset").reshape(self.batch_size)
        if self._emit_restored_episodes and mask is None:
            self._emit_restored_episodes = False
            return self._to_tensordict(self.task.last, with_reward=False)
        return self._to_tensordict(self.task.reset(mask), with_reward=False)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        return self._to_tensordict(self.task.step(tensordict.get("action")), with_reward=True)

    def _set_seed(self, seed: int | None) -> None:
        self.task.seed(0 if seed is None else seed)


def make_env(
    world: str | Path | World | Any = "first",
    num_envs: int = 1,
    device: torch.device | str = "cpu",
    seed: int = 0,
    fixed_goals: torch.Tensor | None = None,
    config: EnvConfig | None = None,
    **overrides: Any,
) -> NavEnv:
    """Build a :class:`NavEnv`; ``world`` is a name, a YAML path, a mapping or a ``World``.

    Keyword ``overrides`` set :class:`~tb3rl.envs.config.EnvConfig` fields, e.g. ``lidar_noise_std=0``.
    """
    if torch.device(device).type == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"device: '{device}' was asked for but CUDA is not available (use cpu)")
    if config is None:
        config = EnvConfig.from_overrides(**overrides)
    elif overrides:
        raise TypeError("pass either config or keyword overrides, not both")
    return NavEnv(world_from_config(world), config, num_envs, device, seed, fixed_goals)
