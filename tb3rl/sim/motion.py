"""Where a world's moving obstacles are at any time: one function of the obstacle clock for both backends.

Both simulators place the cylinders with :meth:`ObstacleMotion.centers`, in float64 from the same clock
values, so they agree on where every obstacle is to the bit and differ only in how they cast rays and
resolve contact. The clock is each robot's own (an episode's start time plus its steps), which is what
lets a batch of robots see the obstacles at different phases.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

from tb3rl.worlds import Rotation, WaypointLoop, World


@dataclass(frozen=True)
class _Orbit:
    about: tuple[float, float]
    radius: float
    angle: float  # at time 0
    rate: float

    def centers(self, times: Tensor) -> Tensor:
        angle = self.angle + self.rate * times
        return torch.stack(
            (self.about[0] + self.radius * torch.cos(angle), self.about[1] + self.radius * torch.sin(angle)), -1
        )

    @property
    def speed(self) -> float:
        return abs(self.rate) * self.radius

    def to(self, device: torch.device) -> _Orbit:
        return self


class _Loop:
    """A closed polyline walked at constant speed: the position is the point at arc length speed * t."""

    def __init__(self, vertices: list[tuple[float, float]], speed: float) -> None:
        self.points = torch.tensor(vertices, dtype=torch.float64)  # [V, 2], closed: the last is the first
        legs = self.points[1:] - self.points[:-1]
        self.lengths = torch.linalg.vector_norm(legs, dim=-1)  # [V - 1]
        self.starts = torch.cat((torch.zeros(1, dtype=torch.float64), self.lengths.cumsum(0)[:-1]))
        self.total = float(self.lengths.sum())
        self.speed = speed

    def to(self, device: torch.device) -> _Loop:
        self.points, self.lengths, self.starts = (t.to(device) for t in (self.points, self.lengths, self.starts))
        return self

    def centers(self, times: Tensor) -> Tensor:
        along = torch.remainder(self.speed * times, self.total)
        leg = (torch.searchsorted(self.starts, along, right=True) - 1).clamp(0, len(self.lengths) - 1)
        fraction = ((along - self.starts[leg]) / self.lengths[leg]).clamp(0, 1)[..., None]
        return torch.lerp(self.points[leg], self.points[leg + 1], fraction)


def checked_clock(clock: Tensor, num_envs: int) -> Tensor:
    """A saved obstacle clock as float64 [N], or ValueError (a checkpoint's is not trusted)."""
    if not isinstance(clock, Tensor) or clock.shape != (num_envs,) or clock.is_complex():
        raise ValueError(f"sim clock: expected {num_envs} times, got {getattr(clock, 'shape', type(clock).__name__)}")
    clock = clock.double()
    if not bool((torch.isfinite(clock) & (clock >= 0)).all()):
        raise ValueError("sim clock: expected finite times >= 0 s")
    return clock.clone()


class ObstacleMotion:
    """The world's moving circles (``World.moving``, in that order): centres and gaps at any times."""

    def __init__(self, paths: list[_Orbit | _Loop], radii: list[float]) -> None:
        self.paths = paths
        self.radii = torch.tensor(radii, dtype=torch.float64)  # [M]
        self.speeds = torch.tensor([path.speed for path in paths], dtype=torch.float64)  # [M] m/s, at most

    @classmethod
    def from_world(cls, world: World) -> ObstacleMotion:
        paths: list[_Orbit | _Loop] = []
        for circle in world.moving:
            motion = circle.motion
            (cx, cy) = circle.center
            if isinstance(motion, Rotation):
                (ax, ay) = motion.about
                paths.append(
                    _Orbit(motion.about, math.hypot(cx - ax, cy - ay), math.atan2(cy - ay, cx - ax), motion.rate)
                )
            else:
                assert isinstance(motion, WaypointLoop)
                paths.append(_Loop(motion.vertices(circle.center), motion.speed))
        return cls(paths, [circle.radius for circle in world.moving])

    def to(self, device: torch.device) -> ObstacleMotion:
        """This motion with its tables on ``device`` (moved in place)."""
        self.paths = [path.to(device) for path in self.paths]
        self.radii, self.speeds = self.radii.to(device), self.speeds.to(device)
        return self

    @property
    def count(self) -> int:
        return len(self.paths)

    @staticmethod
    def step_times(clock: Tensor, substeps: int, substep_dt: float) -> Tensor:
        """[K, N] obstacle times at the end of each physics sub-step of a control step begun at ``clock``
        [N] (float64): the times both backends check contact at."""
        steps = torch.arange(1, substeps + 1, dtype=torch.float64, device=clock.device)[:, None]
        return clock.double() + steps * substep_dt

    def centers(self, times: Tensor) -> Tensor:
        """[..., M, 2] float64 centres at ``times`` [...] (seconds of obstacle clock)."""
        times = times.double()
        return torch.stack([path.centers(times) for path in self.paths], -2)

    def gaps(self, points: Tensor, times: Tensor) -> Tensor:
        """[..., M] signed distance from ``points`` [..., 2] to each cylinder's surface at ``times`` [...]."""
        offset = points.double()[..., None, :] - self.centers(times)
        return torch.linalg.vector_norm(offset, dim=-1) - self.radii

    def clearance(self, points: Tensor, times: Tensor) -> Tensor:
        """[...] signed distance to the nearest moving cylinder, in ``points``' dtype."""
        return self.gaps(points, times).amin(-1).to(points.dtype)

    def cast_rays(self, origins: Tensor, angles: Tensor, times: Tensor) -> Tensor:
        """Distance along each ray ([B, 2] origins, [B, R] world-frame angles) to the nearest moving
        cylinder at ``times`` [B], ``inf`` where none is hit; in ``angles``' dtype. The same closed form as
        tb3rl.sim.geometry's static circles."""
        centers = self.centers(times).to(angles.dtype)  # [B, M, 2]
        fx = origins[:, None, 0] - centers[..., 0]  # [B, M]
        fy = origins[:, None, 1] - centers[..., 1]
        dx, dy = torch.cos(angles)[..., None], torch.sin(angles)[..., None]  # [B, R, 1]
        b = dx * fx[:, None] + dy * fy[:, None]  # [B, R, M]
        radii = self.radii.to(angles.dtype)
        disc = b * b - (fx * fx + fy * fy - radii * radii)[:, None]
        t = -b - torch.sqrt(disc.clamp_min(0))
        return torch.where((disc >= 0) & (t >= 0), t, torch.inf).amin(-1)
