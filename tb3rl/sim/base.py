"""The small interface every simulator backend implements, and the drive model they share.

The task (goals, rewards, sensing noise, termination) lives in :mod:`tb3rl.envs.task` and talks
to a backend only through :class:`Simulator`, so backends are interchangeable: ``pymunk`` is the
reference physics, ``torch`` the vectorised one, and both must agree (``tests/test_backends.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import torch
from torch import Tensor

from tb3rl import robot


@dataclass(frozen=True)
class SimParams:
    """What a backend needs to know about the robot; defaults are the Burger's (tb3rl.robot)."""

    control_dt: float = robot.CONTROL_DT
    substeps: int = robot.PHYSICS_SUBSTEPS
    wheel_separation: float = robot.WHEEL_SEPARATION
    max_wheel_acceleration: float = robot.MAX_WHEEL_ACCELERATION
    body_radius: float = robot.BODY_RADIUS
    lidar_offset: float = robot.LIDAR_MOUNT_OFFSET
    lidar_range_max: float = robot.LIDAR_RANGE_MAX
    num_beams: int = robot.NUM_BEAMS

    @property
    def substep_dt(self) -> float:
        return self.control_dt / self.substeps


class Simulator(Protocol):
    """A batch of ``num_envs`` independent robots in copies of one world."""

    num_envs: int
    device: torch.device

    def reset(self, env_ids: Tensor, poses: Tensor) -> None:
        """Place robots ``env_ids`` ([K] long) at ``poses`` ([K, 3] x, y, yaw), wheels at rest."""

    def step(self, linear: Tensor, angular: Tensor) -> Tensor:
        """Drive every robot for one control step towards the commanded body velocities ([N]).

        Returns [N] bool: whether the body touched anything during the step.
        """

    @property
    def obstacle_clock(self) -> Tensor:
        """[N] float64 seconds of each robot's obstacle clock (where tb3rl.sim.motion puts moving cylinders)."""

    def poses(self, env_ids: Tensor | None = None) -> Tensor:
        """[N, 3] x, y, yaw (yaw wrapped to [-pi, pi]); [K, 3] for ``env_ids`` only."""

    def scan(self, env_ids: Tensor | None = None) -> Tensor:
        """[N, num_beams] noiseless ranges, ``inf`` past ``lidar_range_max``; [K, ...] for ``env_ids``."""

    def state_dict(self) -> dict[str, Tensor]:
        """The robots' dynamic state (poses, wheel speeds), for checkpoints."""

    def load_state_dict(self, state: dict[str, Tensor]) -> None:
        """Put the robots back where ``state_dict`` found them."""

    def live_rows(self, rows: slice) -> object | None:
        """Robots ``rows`` as they are, to hand to another simulator of this process (``adopt_rows``); None
        where ``state_dict`` already restores them to the bit."""

    def adopt_rows(self, parts: list[object]) -> None:
        """Take over the robots ``live_rows`` gave, in order, in place of this simulator's own."""


def wheel_targets(linear: Tensor, angular: Tensor, wheel_separation: float, dim: int = -1) -> Tensor:
    """Wheel surface speeds (left, right) of a differential drive, stacked along ``dim``."""
    half = angular * (wheel_separation / 2)
    return torch.stack((linear - half, linear + half), dim=dim)


def wrap_angle(angle: Tensor) -> Tensor:
    return torch.atan2(torch.sin(angle), torch.cos(angle))
