"""The navigation task on top of any simulator backend: goals, sensing, reward, termination.

Everything here is batched over environments and backend-agnostic, so the TorchRL and
Gymnasium environments, and both backends, share one definition of the paper's task.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import torch
from torch import Tensor

from tb3rl.envs.config import EnvConfig
from tb3rl.errors import ConfigError, shown
from tb3rl.ranges import MAX_SEED
from tb3rl.sim.base import SimParams, Simulator, wrap_angle
from tb3rl.sim.geometry import LOOP_THRESHOLD, WorldGeometry
from tb3rl.worlds import World

MAX_GOAL_ROUNDS = 100  # rejection rounds before a goal region is declared too crowded
# m: float32 grid points differ from ROBOTIS's float64 decimals in the last digits; a grid point on a
# square's edge or exactly 1 m away counts as ROBOTIS counts it
GRID_TOLERANCE = 1e-4


def check_seed(seed: Any) -> None:
    """None or an integer in [0, 2**63 - 1]: one line naming it, before any generator is touched."""
    if seed is None:
        return
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or not 0 <= int(seed) <= MAX_SEED:
        raise ValueError(f"seed: {shown(seed)} is not an integer in [0, 2**63 - 1]")


def check_num_envs(num_envs: Any) -> None:
    if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
        raise ConfigError(f"num_envs: expected an integer >= 1, got {shown(num_envs)}")


def make_simulator(world: World, num_envs: int, config: EnvConfig, device: torch.device) -> Simulator:
    params = SimParams(
        control_dt=config.control_dt,
        substeps=config.physics_substeps,
        max_wheel_acceleration=config.max_wheel_acceleration,
        lidar_range_max=config.lidar_range_max,
    )
    if config.sim == "pymunk":
        from tb3rl.sim.pymunk_sim import PymunkSimulator

        return PymunkSimulator(world, num_envs, params, device)
    from tb3rl.sim.torch_sim import TorchSimulator

    return TorchSimulator(
        world, num_envs, params, device, dtype=getattr(torch, config.sim_dtype), compile=config.sim_compile
    )


@dataclass
class StepResult:
    observation: Tensor  # [N, history.size] float32: this step's frame (beams + 2) last
    reward: Tensor  # [N] float32
    terminated: Tensor  # [N] bool
    truncated: Tensor  # [N] bool
    success: Tensor  # [N] bool
    collision: Tensor  # [N] bool
    sim_time: Tensor  # [N] float32, seconds since the episode began
    pose: Tensor  # [N, 3] float32
    goal: Tensor  # [N, 2] float32


class NavTask:
    """The paper's goal-reaching task for ``num_envs`` robots in one world.

    ``seed`` may be a list: the robots then form that many equal blocks ("members" of a
    population), each drawing its goals and lidar noise from its own generator, so a block's
    episodes do not depend on which blocks run beside it. One seed is one block.
    """

    def __init__(
        self,
        world: World,
        config: EnvConfig,
        num_envs: int,
        device: torch.device | str = "cpu",
        seed: int | Sequence[int] = 0,
        fixed_goals: Tensor | None = None,
        check_actions: bool = True,
    ) -> None:
        """``check_actions=False`` skips the range check of each step's actions, for callers whose
        policy only emits valid indices (the trainers): the check reads the device on the host."""
        config.validate()
        check_num_envs(num_envs)
        seeds = [int(seed)] if isinstance(seed, int) else [int(s) for s in seed]
        if not seeds or num_envs % len(seeds):
            raise ValueError(f"num_envs={num_envs} does not split into {len(seeds)} equal blocks")
        self.world = world
        self.config = config
        self.num_envs = num_envs
        self.device = torch.device(device)
        self.check_actions = check_actions
        self.sim = make_simulator(world, num_envs, config, self.device)
        self.geometry = WorldGeometry.from_world(world).to(self.device, torch.float32)
        self.num_beams = SimParams().num_beams
        self.history = config.history
        self.observation_size = self.history.size
        self.angular_table = torch.tensor(config.angular_velocities, device=self.device)
        self.num_actions = len(config.angular_velocities)
        self.fixed_goals = None if fixed_goals is None else fixed_goals.to(self.device, torch.float32)
        self.generators = [torch.Generator(device=self.device) for _ in seeds]
        self.block_size = num_envs // len(seeds)
        self.seed(seeds)
        # NaN: no previous goal yet, which a world's goal rule (min_separation, a list) then does not avoid
        self.goal = torch.full((num_envs, 2), math.nan if world.goals.uses_previous else 0.0, device=self.device)
        self._goal_points = torch.tensor(world.goals.points, device=self.device).reshape(-1, 2)
        self.steps = torch.zeros(num_envs, dtype=torch.long, device=self.device)
        start, region = world.start, world.goal_region
        self._start_pose = torch.tensor([start.x, start.y, start.yaw], device=self.device)
        self._goal_low = torch.tensor([region.x[0], region.y[0]], device=self.device)
        self._goal_span = torch.tensor([region.x[1] - region.x[0], region.y[1] - region.y[0]], device=self.device)
        rule = world.goals
        # a grid's points on each axis: low + grid * k, k = 0..steps (ROBOTIS's randrange(-12, 13) / 10)
        self._grid_steps = torch.floor(self._goal_span / rule.grid + 1e-6) if rule.grid else None
        self._keep_out = torch.tensor([[*k.center, k.half] for k in rule.keep_out], device=self.device).reshape(-1, 3)
        self.last = self._blank_result()
        # compiled, the full-batch observation, lidar included, is one fixed-shape graph (its share of a
        # step: benchmarks/env_step_parts.py); the robots just reset and the goal
        # candidates change in number every call, so theirs are dynamic-shape graphs (own wrappers,
        # as in TorchSimulator, so they do not share the fixed-shape graph's cache)
        self._observe_all = self._observe_some = self._observe_with_noise
        self._goal_clearance = self.geometry.clearance
        if config.sim_compile:
            self._observe_all = torch.compile(self._observe_with_noise, dynamic=False)
            self._observe_some = torch.compile(lambda *args: self._observe_with_noise(*args), dynamic=True)
            self._goal_clearance = torch.compile(lambda points: self.geometry.clearance(points), dynamic=True)

    @property
    def generator(self) -> torch.Generator:
        """The first block's stream (the only one of a single-seed task)."""
        return self.generators[0]

    def seed(self, seed: int | Sequence[int]) -> None:
        seeds = [int(seed) + i for i in range(len(self.generators))] if isinstance(seed, int) else seed
        for value in seeds:
            check_seed(value)
        for generator, value in zip(self.generators, seeds, strict=True):
            generator.manual_seed(int(value))

    def _per_block(self, ids: Tensor | None, draw: Callable[..., Tensor], rows: Tensor | None = None) -> Tensor:
        """``draw(count, generator)`` for each block's robots among ``ids`` (sorted; None: all), joined in order;
        with ``rows`` (one per robot of ``ids``), ``draw(count, generator, the block's rows)``."""
        if len(self.generators) == 1:
            count = self.num_envs if ids is None else ids.numel()
            return draw(count, self.generator) if rows is None else draw(count, self.generator, rows)
        if ids is None:
            counts = [self.block_size] * len(self.generators)
        else:
            counts = torch.bincount(ids // self.block_size, minlength=len(self.generators)).tolist()
        parts = [None] * len(counts) if rows is None else rows.split(counts)
        drawn = [(c, g, part) for c, g, part in zip(counts, self.generators, parts, strict=True) if c]
        return torch.cat([draw(c, g) if part is None else draw(c, g, part) for c, g, part in drawn])

    # ------------------------------------------------------------------ goals

    def draw_goals(self, ids: Tensor) -> Tensor:
        """Training goals for the robots ``ids``, by the world's goal rule (tb3rl.worlds.GoalRule)."""
        rule = self.world.goals
        if rule.points:
            return self._per_block(ids, self._goal_from_list, self.goal[ids])
        if rule.uses_previous:
            return self._per_block(ids, self.sample_goals, self.goal[ids])
        return self._per_block(ids, self.sample_goals)

    def _goal_from_list(self, count: int, generator: torch.Generator, previous: Tensor) -> Tensor:
        """One of the world's goal points each, uniformly; not a robot's previous one unless ``repeat``."""
        points = self._goal_points
        same = (previous[:, None, :] == points).all(-1)  # [count, L]
        avoid = same.any(-1) & (not self.world.goals.repeat)
        choices = points.shape[0] - avoid.long()
        drawn = (torch.rand(count, generator=generator, device=self.device) * choices).long()
        drawn = torch.minimum(drawn, choices - 1)
        return points[drawn + (avoid & (drawn >= same.int().argmax(-1))).long()]

    def sample_goals(
        self, count: int, generator: torch.Generator | None = None, previous: Tensor | None = None
    ) -> Tensor:
        """Uniform goals in the world's goal region, rejecting those without free-space clearance (and, with
        ``previous`` goals, those within the world's goals.min_separation of a robot's own).

        Rejection in rounds: each round draws one candidate for every row still without a goal, in
        order. The candidates of several rounds are drawn and checked in one block, the rounds are
        replayed on it, and the generator is left where round-by-round drawing leaves it (a CPU
        generator's draws do not depend on how they are split): the same goals for one clearance
        call instead of one per round, about 3 at a time (benchmarks/env_step_parts.py).
        """
        generator = self.generator if generator is None else generator
        goals = torch.empty(count, 2, device=self.device)
        pending = torch.arange(count, device=self.device)  # rows still without a goal, in order
        first = self.world.goals.first
        if first is not None and previous is not None:  # a robot's first goal is the rule's, not drawn
            fresh = previous[:, 0].isnan()
            goals[fresh] = torch.tensor(first, device=self.device)
            pending = pending[~fresh]
        rounds = 0
        while pending.numel() and rounds < MAX_GOAL_ROUNDS:
            state = generator.get_state()
            # blocks stay on the side of LOOP_THRESHOLD the rounds' own batches are on: the same arithmetic
            wanted = pending.numel()
            size = wanted if wanted >= LOOP_THRESHOLD else min(2 * wanted + 8, LOOP_THRESHOLD - 1)
            block = self._goal_candidates(torch.rand(size, 2, generator=generator, device=self.device))
            free = self._goal_clearance(block) >= self.config.goal_clearance
            if self.world.goals.keep_out:
                free = free & ~self._kept_out(block)
            used = 0
            while pending.numel() and used + pending.numel() <= size and rounds < MAX_GOAL_ROUNDS:
                drawn = pending.numel()
                accepted = free[used : used + drawn]
                if previous is not None:  # NaN, no previous goal, is never too close
                    accepted = accepted & ~self._near_previous(block[used : used + drawn], previous[pending])
                goals[pending[accepted]] = block[used : used + drawn][accepted]
                pending = pending[~accepted]
                used += drawn
                rounds += 1
            generator.set_state(state)
            torch.rand(used, 2, generator=generator, device=self.device)  # consume what the rounds used
        if pending.numel():
            rule = self.world.goals
            ruled = rule.keep_out or rule.min_separation or rule.min_axis_separation
            raise ConfigError(
                f"world '{self.world.name}': could not sample goals with {self.config.goal_clearance} m "
                "clearance in the goal region; lower env.goal_clearance or enlarge goal_region"
                + (" or loosen the world's goals rule (keep_out, min_separation, min_axis_separation)" if ruled else "")
            )
        return goals

    def _goal_candidates(self, uniform: Tensor) -> Tensor:
        """[K, 2] candidate goals from [K, 2] uniform numbers: in the goal region, or on its grid."""
        if self._grid_steps is None:
            return self._goal_low + self._goal_span * uniform
        k = torch.minimum(torch.floor(uniform * (self._grid_steps + 1)), self._grid_steps)
        return self._goal_low + self.world.goals.grid * k

    def _kept_out(self, goals: Tensor) -> Tensor:
        """[K] whether each goal lies in one of the rule's keep-out squares (both axes within, inclusive)."""
        squares = self._keep_out
        offset = (goals[:, None, :] - squares[None, :, :2]).abs()
        return (offset <= squares[None, :, 2:] + GRID_TOLERANCE).all(-1).any(-1)

    def _near_previous(self, goals: Tensor, previous: Tensor) -> Tensor:
        """[K] whether each goal is too near its robot's previous goal (NaN, none, is never near)."""
        rule = self.world.goals
        near = torch.linalg.vector_norm(goals - previous, dim=-1) < rule.min_separation
        if rule.min_axis_separation > 0:
            near = near | ((goals - previous).abs() < rule.min_axis_separation - GRID_TOLERANCE).all(-1)
        return near

    # ------------------------------------------------------------------ reset / step

    def reset(self, mask: Tensor | None = None, poses: Tensor | None = None, goals: Tensor | None = None) -> StepResult:
        """Reset the environments where ``mask`` ([N] bool) is set; ``poses``/``goals`` are per reset env."""
        if mask is None:
            mask = torch.ones(self.num_envs, dtype=torch.bool, device=self.device)
        ids = mask.nonzero().squeeze(-1)
        count = ids.numel()
        if count == 0:
            return self.last
        if poses is None:
            poses = self._start_pose.expand(count, 3)
        if goals is None:
            goals = self.fixed_goals[ids] if self.fixed_goals is not None else self.draw_goals(ids)
        self.sim.reset(ids, poses, self._motion_clocks(ids))
        self.goal[ids] = goals.to(self.device, torch.float32)
        self.steps[ids] = 0
        # observe only the robots just placed: the others keep their last step's result
        no = torch.zeros(count, dtype=torch.bool, device=self.device)
        observed = self._observe(no, ids)
        fresh = replace(
            observed,
            observation=self.history.first(observed.observation),
            reward=torch.zeros(count, device=self.device),
            terminated=no,
            truncated=no,
            success=no,
            collision=no,
        )
        # out of place: whoever holds the previous result keeps it unchanged
        merged = {name: getattr(self.last, name).index_put((ids,), value) for name, value in vars(fresh).items()}
        self.last = StepResult(**merged)
        return self.last

    def _motion_clocks(self, ids: Tensor) -> Tensor | None:
        """The moving obstacles' clock at the start of the episodes of ``ids``: the world's motion_start_s,
        uniform per episode from each block's stream where it is a range (nothing drawn otherwise)."""
        low, high = self.world.motion_start
        if not self.world.moving or (low == 0 and high == 0):
            return None
        if low == high:
            return torch.full((ids.numel(),), low, dtype=torch.float64, device=self.device)

        def draw(count: int, generator: torch.Generator) -> Tensor:
            return torch.rand(count, generator=generator, dtype=torch.float64, device=self.device)

        return low + (high - low) * self._per_block(ids, draw)

    def step(self, action: Tensor) -> StepResult:
        """One control period; ``action``: an index per robot, or with env.actions=continuous an angular
        velocity per robot ([N] or [N, 1]), clipped to env.angular_range, or with env.actions=twist
        [linear, angular] per robot ([N, 2]), each clipped to its range."""
        cfg = self.config
        if cfg.continuous:
            command = self._command(action)
            angular = command[:, -1]
            linear = command[:, 0] if cfg.twist else torch.full_like(angular, cfg.linear_velocity)
        else:
            angular = self.angular_table[self._checked(action) if self.check_actions else action.long()]
            linear = torch.full_like(angular, cfg.linear_velocity)
        touched = self.sim.step(linear, angular)
        self.steps += 1
        observed = self._observe(touched)
        observed.observation = self.history.next(self.last.observation, observed.observation)  # one frame: itself
        self.last = observed
        return self.last

    def _command(self, action: Tensor) -> Tensor:
        """Continuous actions as [N, commands] float32 within their ranges; NaN or a wrong shape is an error."""
        action = torch.as_tensor(action, device=self.device, dtype=torch.float32)
        low, high = (torch.tensor(b, device=self.device) for b in self.config.command_bounds)
        shapes = ([(self.num_envs,)] if low.numel() == 1 else []) + [(self.num_envs, low.numel())]
        if action.shape not in shapes:
            expected = " or ".join(str(list(shape)) for shape in shapes)
            raise ValueError(f"action: shape {list(action.shape)}, expected {expected}")
        if self.check_actions and not bool(torch.isfinite(action).all()):
            unit = "[m/s, rad/s]" if self.config.twist else "rad/s"
            raise ValueError(f"action: a continuous action is not a finite number (expected {unit})")
        return action.reshape(self.num_envs, low.numel()).clamp(low, high)

    def _checked(self, action: Tensor) -> Tensor:
        """Action indices 0..num_actions-1 as long; anything else (-1, 2.7, NaN) is an error naming it."""
        action = torch.as_tensor(action, device=self.device)
        if action.shape != (self.num_envs,):
            raise ValueError(
                f"action: shape {list(action.shape)}, expected [{self.num_envs}] (one action index per robot, "
                "not one-hot)"
            )
        if action.dtype.is_floating_point:
            whole = torch.isfinite(action) & (action == torch.round(action))
            if not bool(whole.all()):
                bad = action[~whole][0].item()
                raise ValueError(f"action {bad!r} is not an integer (expected 0..{self.num_actions - 1})")
        action = action.long()
        wrong = (action < 0) | (action >= self.num_actions)
        if bool(wrong.any()):
            raise ValueError(f"action {action[wrong][0].item()} is out of range (expected 0..{self.num_actions - 1})")
        return action

    def _observe(self, touched: Tensor, env_ids: Tensor | None = None) -> StepResult:
        """The result of the last step for every robot, or for ``env_ids`` only."""
        if env_ids is None:
            return self._observe_all(touched, self._lidar_noise(None))
        return self._observe_some(touched, self._lidar_noise(env_ids), env_ids)

    def _lidar_noise(self, env_ids: Tensor | None) -> Tensor | None:
        """Unit Gaussian noise for the scans of ``env_ids`` (None: all), drawn eagerly: a generator
        cannot enter a compiled graph."""
        if self.config.lidar_noise_std <= 0:
            return None
        return self._per_block(
            env_ids, lambda count, g: torch.randn((count, self.num_beams), generator=g, device=self.device)
        )

    def _observe_with_noise(self, touched: Tensor, noise: Tensor | None, env_ids: Tensor | None = None) -> StepResult:
        cfg = self.config
        ranges = self._read_lidar(noise, env_ids)
        pose = self.sim.poses(env_ids).to(torch.float32)
        goal = self.goal if env_ids is None else self.goal[env_ids]
        steps = self.steps if env_ids is None else self.steps[env_ids]
        offset = goal - pose[:, :2]
        heading = wrap_angle(torch.atan2(offset[:, 1], offset[:, 0]) - pose[:, 2])
        distance = torch.linalg.vector_norm(offset, dim=-1)
        if cfg.distance_decimals is not None:
            distance = torch.round(distance, decimals=cfg.distance_decimals)
        collision = touched | (ranges < cfg.collision_distance).any(-1)
        success = (distance < cfg.goal_radius) & ~collision
        terminated = success | collision
        truncated = (steps >= cfg.max_steps) & ~terminated
        reward = torch.where(
            success,
            cfg.reward_goal,
            torch.where(collision, cfg.reward_collision, cfg.reward_step),
        ).to(torch.float32)
        observation = torch.cat((ranges, heading[:, None], distance[:, None]), -1)
        sim_time = steps.to(torch.float32) * cfg.control_dt
        return StepResult(observation, reward, terminated, truncated, success, collision, sim_time, pose, goal.clone())

    def _read_lidar(self, noise: Tensor | None, env_ids: Tensor | None = None) -> Tensor:
        """Noisy LDS ranges with the authors' substitutes for out-of-range readings."""
        cfg = self.config
        ranges = self.sim.scan(env_ids).to(torch.float32)
        if noise is not None:
            ranges = ranges + cfg.lidar_noise_std * noise
        beyond = cfg.lidar_range_max if cfg.lidar_beyond_range_value is None else cfg.lidar_beyond_range_value
        below = cfg.lidar_range_min if cfg.lidar_below_range_value is None else cfg.lidar_below_range_value
        ranges = torch.where(ranges > cfg.lidar_range_max, beyond, ranges)
        return torch.where(ranges < cfg.lidar_range_min, below, ranges)

    def _blank_result(self) -> StepResult:
        n, d = self.num_envs, self.device
        flags = torch.zeros(n, dtype=torch.bool, device=d)
        return StepResult(
            observation=torch.zeros(n, self.observation_size, device=d),
            reward=torch.zeros(n, device=d),
            terminated=flags,
            truncated=flags,
            success=flags,
            collision=flags,
            sim_time=torch.zeros(n, device=d),
            pose=torch.zeros(n, 3, device=d),
            goal=torch.zeros(n, 2, device=d),
        )

    # ------------------------------------------------------------------ state for checkpoints

    def state_dict(self) -> dict:
        """The random stream and every robot's episode in flight (pose, wheels, goal, step, last result)."""
        if len(self.generators) > 1:
            raise NotImplementedError("a task of several blocks is saved block by block (tb3rl.population)")
        return {
            "generator": self.generator.get_state(),
            "sim": self.sim.state_dict(),
            "goal": self.goal.clone(),
            "steps": self.steps.clone(),
            "last": {name: value.clone() for name, value in vars(self.last).items()},
        }

    def load_state_dict(self, state: dict) -> None:
        """Checkpoints written before the episodes in flight were saved carry the random stream only."""
        self.generator.set_state(state["generator"])
        if "sim" in state:
            self.sim.load_state_dict(state["sim"])
            self.goal = state["goal"].to(self.device).clone()
            self.steps = state["steps"].to(self.device).clone()
            self.last = StepResult(**{name: value.to(self.device) for name, value in state["last"].items()})
