"""Reference physics: one pymunk space per environment, one segment query per lidar beam."""

from __future__ import annotations

import math

import pymunk
import torch
from torch import Tensor

from tb3rl import robot
from tb3rl.sim.base import SimParams, wheel_targets
from tb3rl.sim.motion import ObstacleMotion, checked_clock
from tb3rl.worlds import Box, Circle, Polygon, Segment, World

_ROBOT_CATEGORY = 0b10
_LIDAR_FILTER = pymunk.ShapeFilter(mask=pymunk.ShapeFilter.ALL_MASKS() ^ _ROBOT_CATEGORY)


def _is_convex(points: list[tuple[float, float]]) -> bool:
    signs = set()
    n = len(points)
    for i in range(n):
        (ax, ay), (bx, by), (cx, cy) = points[i], points[(i + 1) % n], points[(i + 2) % n]
        cross = (bx - ax) * (cy - by) - (by - ay) * (cx - bx)
        if abs(cross) > 1e-12:
            signs.add(cross > 0)
    return len(signs) <= 1


def _static_shapes(world: World, body: pymunk.Body) -> list[pymunk.Shape]:
    """pymunk shapes for a world's obstacles; non-convex polygons become their edges."""
    shapes: list[pymunk.Shape] = []
    for obstacle in world.static_obstacles:  # the moving ones: kinematic bodies of their own (_RobotSpace)
        if isinstance(obstacle, Circle):
            shapes.append(pymunk.Circle(body, obstacle.radius, offset=obstacle.center))
        elif isinstance(obstacle, Segment) and obstacle.thickness == 0:
            shapes.append(pymunk.Segment(body, obstacle.start, obstacle.end, 0.0))
        elif isinstance(obstacle, Polygon) and not _is_convex(list(obstacle.points)):
            loop = list(obstacle.points)
            shapes += [pymunk.Segment(body, a, b, 0.0) for a, b in zip(loop, loop[1:] + loop[:1], strict=True)]
        else:
            assert isinstance(obstacle, Box | Polygon | Segment)
            shapes.append(pymunk.Poly(body, obstacle.vertices()))
    return shapes


class _RobotSpace:
    """One robot in its own copy of the world."""

    def __init__(self, world: World, params: SimParams) -> None:
        self.space = pymunk.Space()
        self.space.collision_slop = 1e-4  # the default 0.1 (in metres here) would allow 10 cm overlap
        self.space.add(*_static_shapes(world, self.space.static_body))
        self.body = pymunk.Body(mass=1.0, moment=math.inf)
        self.shape = pymunk.Circle(self.body, params.body_radius)
        self.shape.filter = pymunk.ShapeFilter(categories=_ROBOT_CATEGORY)
        self.space.add(self.body, self.shape)
        # moving cylinders: kinematic bodies, placed at every sub-step where tb3rl.sim.motion says
        self.movers = [pymunk.Body(body_type=pymunk.Body.KINEMATIC) for _ in world.moving]
        for body, circle in zip(self.movers, world.moving, strict=True):
            self.space.add(body, pymunk.Circle(body, circle.radius))
        self.body.velocity_func = self._command_velocity
        self.wheels = [0.0, 0.0]
        self.wheel_separation = params.wheel_separation
        self._schedule: list[tuple[float, float]] = []
        self._next = 0

    def _set_velocity(self, left: float, right: float) -> None:
        v = (left + right) / 2
        heading = self.body.angle
        self.body.velocity = (v * math.cos(heading), v * math.sin(heading))
        self.body.angular_velocity = (right - left) / self.wheel_separation

    def _command_velocity(self, body: pymunk.Body, gravity: object, damping: float, dt: float) -> None:
        """pymunk's velocity phase: command the next sub-step's wheel speeds, then let the contact
        solver correct them, so the next position update already respects contacts."""
        self._next = min(self._next + 1, len(self._schedule) - 1)
        self._set_velocity(*self._schedule[self._next])

    def place_movers(self, centers: list[list[float]]) -> None:
        """Moving cylinders at ``centers`` ([M] of [x, y]), at rest."""
        for body, center in zip(self.movers, centers, strict=True):
            body.position, body.velocity = tuple(center), (0.0, 0.0)
            self.space.reindex_shapes_for_body(body)

    def drive(self, schedule: list[tuple[float, float]], dt: float, movers: list | None = None) -> bool:
        """Advance one control step through the per-sub-step wheel speeds; True on any contact.
        ``movers``: the moving cylinders' centres [K + 1][M][x, y] at the step's start and each sub-step."""
        self._schedule, self._next = schedule, 0
        self._set_velocity(*schedule[0])
        touched = False
        for k in range(len(schedule)):
            if movers is not None:  # standing at movers[k]: moving so that the sub-step ends at movers[k + 1]
                for body, (ax, ay), (bx, by) in zip(self.movers, movers[k], movers[k + 1], strict=True):
                    body.velocity = ((bx - ax) / dt, (by - ay) / dt)
            self.space.step(dt)
            if movers is not None:
                self.place_movers(movers[k + 1])
            touched = touched or bool(self.space.shape_query(self.shape))
        return touched


class PymunkSimulator:
    """Rigid-body reference: the robot is a dynamic disc that pymunk keeps out of obstacles."""

    def __init__(
        self, world: World, num_envs: int, params: SimParams | None = None, device: torch.device | str = "cpu"
    ) -> None:
        self.world = world
        self.num_envs = num_envs
        self.params = params or SimParams()
        self.device = torch.device(device)
        self._robots = [_RobotSpace(world, self.params) for _ in range(num_envs)]
        self._beams = robot.beam_angles(self.params.num_beams)
        self.motion = ObstacleMotion.from_world(world) if world.moving else None
        self._clock = torch.zeros(num_envs, dtype=torch.float64)  # obstacle time, s (as TorchSimulator's)

    def reset(self, env_ids: Tensor, poses: Tensor, clock: Tensor | None = None) -> None:
        self._clock[env_ids.cpu()] = 0.0 if clock is None else clock.cpu().double()
        self._place_movers(env_ids.tolist())
        for env_id, (x, y, yaw) in zip(env_ids.tolist(), poses.tolist(), strict=True):
            r = self._robots[env_id]
            r.body.position = (x, y)
            r.body.angle = yaw
            r.body.velocity = (0.0, 0.0)
            r.body.angular_velocity = 0.0
            r.wheels = [0.0, 0.0]
            r.space.reindex_shapes_for_body(r.body)

    def step(self, linear: Tensor, angular: Tensor) -> Tensor:
        p = self.params
        max_change = p.max_wheel_acceleration * p.substep_dt
        targets = wheel_targets(linear.double(), angular.double(), p.wheel_separation).tolist()
        contacts = []
        movers: list = [None] * self.num_envs
        if self.motion is not None:
            times = torch.cat((self._clock[None], self.motion.step_times(self._clock, p.substeps, p.substep_dt)))
            movers = self.motion.centers(times).transpose(0, 1).tolist()  # [N][K + 1][M][x, y]
            self._clock = times[-1]  # as TorchSimulator's: the last sub-step's time
        for r, (target_left, target_right), centers in zip(self._robots, targets, movers, strict=True):
            left, right = r.wheels
            schedule = []
            for _ in range(p.substeps):
                left += min(max(target_left - left, -max_change), max_change)
                right += min(max(target_right - right, -max_change), max_change)
                schedule.append((left, right))
            r.wheels = [left, right]
            contacts.append(r.drive(schedule, p.substep_dt, centers))
        return torch.tensor(contacts, dtype=torch.bool, device=self.device)

    def state_dict(self) -> dict[str, Tensor]:
        """Bodies and wheels, robots on the last dimension (as the torch backend's); pymunk's own solver
        caches are not saved, so a restored space agrees to about 1e-3 m, not to the bit
        (tests/test_envs.py): a hand-over within the process moves the spaces instead (``live_rows``)."""
        rows = [
            (*r.body.position, r.body.angle, *r.body.velocity, r.body.angular_velocity, *r.wheels) for r in self._robots
        ]
        body_rows = torch.tensor(rows, dtype=torch.float64).reshape(len(rows), 8).T.contiguous()
        return {"body_rows": body_rows, "clock": self._clock.clone()}

    def load_state_dict(self, state: dict[str, Tensor]) -> None:
        """``body_rows`` [8, N]; ``bodies`` [N, 8] is the layout of checkpoints written before it."""
        bodies = state["body_rows"].T if "body_rows" in state else state["bodies"]
        for r, (x, y, angle, vx, vy, spin, left, right) in zip(self._robots, bodies.tolist(), strict=True):
            r.body.position, r.body.angle = (x, y), angle
            r.body.velocity, r.body.angular_velocity = (vx, vy), spin
            r.wheels = [left, right]
            r.space.reindex_shapes_for_body(r.body)
        self._clock = checked_clock(state.get("clock", torch.zeros(self.num_envs, dtype=torch.float64)), self.num_envs)
        self._place_movers(range(self.num_envs))

    def _place_movers(self, env_ids: object) -> None:
        """The moving cylinders of robots ``env_ids`` where their clocks say, at rest."""
        if self.motion is None:
            return
        ids = list(env_ids)
        for env_id, centers in zip(ids, self.motion.centers(self._clock[ids]).tolist(), strict=True):
            self._robots[env_id].place_movers(centers)

    def live_rows(self, rows: slice) -> list[_RobotSpace]:
        return self._robots[rows]

    def adopt_rows(self, parts: list[object]) -> None:
        robots = [robot for part in parts for robot in part]  # type: ignore[attr-defined]
        if len(robots) != self.num_envs:
            raise ValueError(f"{len(robots)} robots handed over to a simulator of {self.num_envs}")
        self._robots = robots  # their cylinders stand where they were; the clock came with load_state_dict

    def _selected(self, env_ids: Tensor | None) -> list[_RobotSpace]:
        return self._robots if env_ids is None else [self._robots[i] for i in env_ids.tolist()]

    @property
    def obstacle_clock(self) -> Tensor:
        return self._clock

    def poses(self, env_ids: Tensor | None = None) -> Tensor:
        rows = [
            (r.body.position.x, r.body.position.y, math.atan2(math.sin(r.body.angle), math.cos(r.body.angle)))
            for r in self._selected(env_ids)
        ]
        return torch.tensor(rows, dtype=torch.float64, device=self.device).reshape(len(rows), 3)

    def scan(self, env_ids: Tensor | None = None) -> Tensor:
        offset, reach = self.params.lidar_offset, self.params.lidar_range_max
        rows = []
        for r in self._selected(env_ids):
            x, y = r.body.position
            yaw = r.body.angle
            ox, oy = x + offset * math.cos(yaw), y + offset * math.sin(yaw)
            row = []
            for beam in self._beams:
                end = (ox + reach * math.cos(yaw + beam), oy + reach * math.sin(yaw + beam))
                hit = r.space.segment_query_first((ox, oy), end, 0.0, _LIDAR_FILTER)
                row.append(hit.alpha * reach if hit is not None else math.inf)
            rows.append(row)
        return torch.tensor(rows, dtype=torch.float64, device=self.device).reshape(len(rows), len(self._beams))
