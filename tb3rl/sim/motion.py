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

    @property
    def period(self) -> float:
        """Seconds of one turn."""
        return 2 * math.pi / abs(self.rate)

    def to(self, device: torch.device) -> _Orbit:
        return self


class _Loop:
    """A closed polyline walked at constant speed: the position is the point at arc length speed * t."""

    def __init__(self, vertices: list[tuple[float, float]], speed: float) -> None:
        points = torch.tensor(vertices, dtype=torch.float64)  # [V, 2], closed: the last is the first
        self.origins, self.legs = points[:-1], points[1:] - points[:-1]  # [V - 1, 2] each
        self.lengths = torch.linalg.vector_norm(self.legs, dim=-1)
        self.starts = torch.cat((self.lengths.new_zeros(1), self.lengths.cumsum(0)[:-1]))  # arc length at each
        self.total, self.speed = float(self.lengths.sum()), speed

    @property
    def period(self) -> float:
        """Seconds of one loop."""
        return self.total / self.speed

    def to(self, device: torch.device) -> _Loop:
        self.origins, self.legs, self.lengths, self.starts = (
            t.to(device) for t in (self.origins, self.legs, self.lengths, self.starts)
        )
        return self

    def centers(self, times: Tensor) -> Tensor:
        along = torch.remainder(self.speed * times, self.total)
        leg = (torch.searchsorted(self.starts, along, right=True) - 1).clamp(0, len(self.starts) - 1)
        fraction = ((along - self.starts[leg]) / self.lengths[leg]).clamp(0, 1)
        return self.origins[leg] + fraction[..., None] * self.legs[leg]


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
        self.radii = radii  # plain numbers: a tensor's values read inside a compiled graph would break it
        self.max_speed = max(path.speed for path in paths)  # m/s: how far a cylinder may go in a step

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
        return self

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

    def tracks(self, count: int) -> Tensor:
        """[count, M, 2] centres at ``count`` times over the longest path's period: every path whole."""
        times = torch.linspace(0.0, max(path.period for path in self.paths), count, dtype=torch.float64)
        return self.centers(times)

    def gaps(self, points: Tensor, times: Tensor) -> Tensor:
        """[..., M] signed distance from ``points`` [..., 2] to each cylinder's surface at ``times`` [...]."""
        offset = points.double()[..., None, :] - self.centers(times)
        return torch.linalg.vector_norm(offset, dim=-1) - offset.new_tensor(self.radii)

    def planes(self, times: Tensor) -> Tensor:
        """[M, 2, ...] float64 centres at ``times`` [...]: each cylinder's x and y with the robots innermost,
        the layout :meth:`clearance` and :meth:`cast_rays` take (compiled kernels vectorise over it)."""
        centers = self.centers(times)
        return centers.permute(-2, -1, *range(times.dim())).contiguous()

    def clearance(self, points: Tensor, planes: Tensor) -> Tensor:
        """[...] signed distance from ``points`` [..., 2] to the nearest moving cylinder standing at ``planes``
        [M, 2, ...] (:meth:`planes`), in ``points``' dtype."""
        x, y = points[..., 0].double(), points[..., 1].double()
        gaps = [torch.hypot(x - cx, y - cy) - r for (cx, cy), r in zip(planes, self.radii, strict=True)]
        return torch.stack(gaps).amin(0).to(points.dtype)

    def cast_rays(self, origins: Tensor, angles: Tensor, planes: Tensor) -> Tensor:
        """Distance along each ray ([B, 2] origins, [B, R] world-frame angles) to the nearest moving
        cylinder standing at ``planes`` [M, 2, B], ``inf`` where none is hit; in ``angles``' dtype. The
        closed form of tb3rl.sim.geometry's looped cast: one cylinder at a time, [R, B] temporaries."""
        dx, dy = torch.cos(angles.T), torch.sin(angles.T)  # [R, B]
        ox, oy = origins[:, 0], origins[:, 1]
        best = torch.full_like(dx, torch.inf)
        for (cx, cy), radius in zip(planes.to(angles.dtype), self.radii, strict=True):
            fx, fy = ox - cx, oy - cy  # [B]
            b = dx * fx + dy * fy  # [R, B]
            t = -b - torch.sqrt(b * b - (fx * fx + fy * fy - radius * radius))  # nan where the ray misses
            best = torch.where((t >= 0) & (t < best), t, best)
        return best.T
