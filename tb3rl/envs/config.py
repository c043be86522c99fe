"""The environment's settings: one flat dataclass, shared by Hydra, ``make_env`` and Gymnasium."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from tb3rl import robot
from tb3rl.errors import ConfigError, UnknownSettingError
from tb3rl.history import MAX_FRAMES, History
from tb3rl.ranges import bounded, check_ranges


@dataclass
class EnvConfig:
    """Task and sensor settings. Defaults are the paper's text (paper-facts section 1).

    The authors' code used ``goal_radius=0.35`` and ``collision_distance=0.18``
    (``conf/thresholds/authors_code.yaml``).
    """

    sim: str = "torch"  # simulator backend: "torch" (vectorised) or "pymunk" (reference physics)
    sim_dtype: str = "float32"  # precision of the torch backend ("float64" matches pymunk to 1e-9)
    # torch.compile the torch backend's lidar and kinematics: a compile at start, then faster at
    # any batch (benchmarks/env_throughput.py); within 1e-4 of eager, not bit-identical, so off by default
    sim_compile: bool = False
    goal_radius: float = bounded(0.25, 0.0, 10.0, low_open=True)  # m, goal reached (paper text)
    collision_distance: float = bounded(0.12, 0.0, 10.0)  # m, any reading below this is a collision (paper text)
    max_steps: int = bounded(500, 1, 10**7)  # steps without goal or collision before an idle truncation (paper)
    reward_goal: float = bounded(200.0, -1e9, 1e9)
    reward_collision: float = bounded(-20.0, -1e9, 1e9)
    reward_step: float = bounded(0.0, -1e9, 1e9)  # the paper's idle and ordinary steps both give 0
    goal_clearance: float = bounded(0.2, 0.0, 10.0)  # m of free space around sampled training goals
    lidar_noise_std: float = bounded(robot.LIDAR_NOISE_STD, 0.0, 10.0)  # m, 0 turns noise off
    lidar_range_min: float = bounded(robot.LIDAR_RANGE_MIN, 0.0, 100.0)
    lidar_range_max: float = bounded(robot.LIDAR_RANGE_MAX, 0.0, 100.0, low_open=True)
    lidar_beyond_range_value: float | None = bounded(2.5, 0.0, 100.0)  # authors: inf -> 2.5; None clips to range max
    lidar_below_range_value: float | None = bounded(0.1, 0.0, 100.0)  # authors: nan -> 0.1; None clips to range min
    distance_decimals: int | None = bounded(2, 0, 8)  # authors round the goal distance to 0.01 m; None keeps it raw
    linear_velocity: float = bounded(robot.LINEAR_VELOCITY, 0.0, 10.0, low_open=True)
    angular_velocities: list[float] = bounded(list(robot.ANGULAR_VELOCITIES), -100.0, 100.0)
    # "discrete": an action is an index into angular_velocities (the paper's); "continuous": an action is
    # the angular velocity itself, clipped to the extremes of angular_velocities (rad/s), at linear_velocity;
    # "twist": an action is [linear m/s, angular rad/s], the linear one clipped to [0, max_linear_velocity]
    actions: str = "discrete"
    max_linear_velocity: float = bounded(robot.MAX_LINEAR_VELOCITY, 0.0, 10.0, low_open=True)  # twist only
    control_dt: float = bounded(robot.CONTROL_DT, 0.0, 10.0, low_open=True)
    physics_substeps: int = bounded(robot.PHYSICS_SUBSTEPS, 1, 10_000)
    max_wheel_acceleration: float = bounded(robot.MAX_WHEEL_ACCELERATION, 0.0, 1000.0, low_open=True)
    # the policy's view of the past (tb3rl.history): the last K frames, oldest first (1: the paper's one frame)
    frame_stack: int = bounded(1, 1, MAX_FRAMES)
    scan_difference: bool = False  # this scan minus the previous one before the frame (not with frame_stack)

    @classmethod
    def from_overrides(cls, **overrides: object) -> EnvConfig:
        """Build from keyword overrides, naming any key that is not a field."""
        names = {f.name for f in fields(cls)}
        for key in overrides:
            if key not in names:
                raise UnknownSettingError(
                    f"unknown environment setting '{key}': unexpected keyword argument '{key}' "
                    f"(expected one of {sorted(names)})"
                )
        return cls(**overrides)  # type: ignore[arg-type]

    def validate(self) -> None:
        check_ranges(vars(self), EnvConfig, "env.")
        if self.sim not in SIM_BACKENDS:
            raise ConfigError(f"env.sim: unknown backend '{self.sim}' (expected one of {sorted(SIM_BACKENDS)})")
        if self.sim_dtype not in {"float32", "float64"}:
            raise ConfigError(f"env.sim_dtype: expected 'float32' or 'float64', got '{self.sim_dtype}'")
        if not self.angular_velocities:
            raise ConfigError("env.angular_velocities: expected at least one action")
        if self.actions not in ACTION_KINDS:
            raise ConfigError(f"env.actions: unknown '{self.actions}' (expected one of {list(ACTION_KINDS)})")
        if self.scan_difference and self.frame_stack > 1:
            raise ConfigError("env.scan_difference: expected frame_stack=1 with it (one history at a time)")

    @property
    def continuous(self) -> bool:
        """An action is a command (an angular velocity, or a twist), not an index (env.actions)."""
        return self.actions != "discrete"

    @property
    def twist(self) -> bool:
        """An action commands the linear velocity too: [linear, angular]."""
        return self.actions == "twist"

    @property
    def angular_range(self) -> tuple[float, float]:
        """A continuous action's bounds: the discrete actions' extremes (the paper's [-1.5, 1.5] rad/s)."""
        return min(self.angular_velocities), max(self.angular_velocities)

    @property
    def linear_range(self) -> tuple[float, float]:
        """A twist's linear bounds: forward only, up to the robot's limit (m/s)."""
        return 0.0, self.max_linear_velocity

    @property
    def command_bounds(self) -> tuple[list[float], list[float]]:
        """A continuous action's lows and highs, one a command: [angular], or a twist's [linear, angular]."""
        (low, high), ranges = self.angular_range, [self.linear_range] if self.twist else []
        return [r[0] for r in ranges] + [low], [r[1] for r in ranges] + [high]

    @property
    def history(self) -> History:
        """The observation's layout over the past (tb3rl.history)."""
        return History(self.frame_stack, self.scan_difference)


SIM_BACKENDS = ("torch", "pymunk")
ACTION_KINDS = ("discrete", "continuous", "twist")


def env_config_from(cfg: Any) -> EnvConfig:
    """A run config's ``env`` node as a validated :class:`EnvConfig`."""
    from omegaconf import OmegaConf

    config = EnvConfig(**OmegaConf.to_container(cfg.env, resolve=True))  # type: ignore[arg-type]
    config.validate()
    return config
