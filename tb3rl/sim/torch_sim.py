"""Vectorised simulator: every robot of the batch advances in one set of tensor operations."""

from __future__ import annotations

import torch
from torch import Tensor

from tb3rl import robot
from tb3rl.sim.base import SimParams, wheel_targets, wrap_angle
from tb3rl.sim.geometry import WorldGeometry
from tb3rl.sim.motion import ObstacleMotion, checked_clock
from tb3rl.worlds import World


class TorchSimulator:
    """Differential-drive kinematics with a wheel acceleration limit and closed-form lidar.

    Integration matches the pymunk backend's (explicit Euler per physics sub-step, velocity from
    the heading at the start of the sub-step), with all sub-steps of a control step computed at
    once by cumulative sums. Contact is found on every sub-step pose at once;
    a robot that touches something stops at its last free sub-step pose, so it never enters an
    obstacle (pymunk instead pushes it back out; either way the task ends the episode).
    Moving cylinders (tb3rl.sim.motion) stand where each robot's own obstacle clock puts them: at
    every sub-step's time for contact, at the step's end for the lidar.

    State and intermediates keep the robots on the last dimension (pose [3, N], wheels [2, N]):
    compiled kernels vectorise over the innermost dimension, and with the three pose numbers or
    the two wheels there the vector lanes mostly idle.
    """

    # devices where only the robots near something get their sub-steps checked for contact: on the
    # CPU that is faster (benchmarks/README.md); elsewhere every robot is checked, because choosing
    # the robots reads a device value on the host each step. Both give the same contacts (tested).
    CULL_CONTACTS_ON = ("cpu",)

    def __init__(
        self,
        world: World,
        num_envs: int,
        params: SimParams | None = None,
        device: torch.device | str = "cpu",
        dtype: torch.dtype = torch.float32,
        compile: bool = False,
    ) -> None:
        self.world = world
        self.num_envs = num_envs
        self.params = params or SimParams()
        self.device = torch.device(device)
        self.dtype = dtype
        self.geometry = WorldGeometry.from_world(world).to(self.device, dtype)
        self.ray_geometry = self._ray_geometry(world)
        self._pose = torch.zeros(3, num_envs, device=self.device, dtype=dtype)  # x, y, yaw rows
        self._wheels = torch.zeros(2, num_envs, device=self.device, dtype=dtype)  # left, right rows
        self._beams = torch.tensor(robot.beam_angles(self.params.num_beams), device=self.device, dtype=dtype)
        steps = torch.arange(1, self.params.substeps + 1, device=self.device, dtype=dtype)
        self._substep_index = steps[:, None]  # [K, 1], broadcast over the robots
        self._rows = torch.arange(num_envs, device=self.device)
        self.motion = ObstacleMotion.from_world(world).to(self.device) if world.moving else None
        self._clock = torch.zeros(num_envs, device=self.device, dtype=torch.float64)  # obstacle time, s
        # the moving cylinders where the clocks put them now, [M, 2, N] (ObstacleMotion.planes): for the
        # lidar and for finding the robots a cylinder may reach in the next step
        self._planes = None if self.motion is None else self.motion.planes(self._clock)
        self.cull_contacts = self.device.type in self.CULL_CONTACTS_ON
        # compiled, the lidar and the kinematics with contact each fuse into a few kernels (how much
        # faster: the torch+compile column of benchmarks/env_throughput.py)
        self._cast = self._cast_subset = self.ray_geometry.cast_rays
        self._clearance_subset = self.geometry.clearance
        self._integrate = self._integrate_eager
        self._moving_planes = None if self.motion is None else self.motion.planes
        if compile:
            self._cast = torch.compile(self._cast, dynamic=False)
            self._integrate = torch.compile(self._integrate_eager, dynamic=False)
            # the robots just reset and those near an obstacle change in number every step: one
            # dynamic-shape graph each (own wrappers, so they do not share the fixed-shape cache)
            self._cast_subset = torch.compile(lambda o, a: self.ray_geometry.cast_rays(o, a), dynamic=True)
            self._clearance_subset = torch.compile(lambda points: self.geometry.clearance(points), dynamic=True)
            if self.motion is not None:
                self._moving_planes = torch.compile(self.motion.planes, dynamic=False)

    def _ray_geometry(self, world: World) -> WorldGeometry:
        """The world's geometry for the lidar: without the faces hidden from the whole arena if it is closed.

        A lidar keeps ``body_radius - |lidar_offset|`` (7.3 cm) from every surface, so it cannot
        cross an arena outline that lies everywhere within half of the body radius of a surface
        (the walls of all three built-in worlds); the lidar then always sees from inside the
        arena, and the wall faces turned away from it are skipped: 12 of the 16 faces of the
        first two worlds, same scans; the compiled lidar at 4096 envs takes 0.79 ms instead of
        1.21 (benchmarks/README.md).
        Poses placed outside the arena of such a world would see through the walls' outer faces.
        """
        arena = world.arena
        if self.geometry.encloses(arena.x, arena.y, gap=self.params.body_radius / 2):
            return self.geometry.hide_back_faces(arena.x, arena.y)
        return self.geometry

    def reset(self, env_ids: Tensor, poses: Tensor, clock: Tensor | None = None) -> None:
        self._pose[:, env_ids] = poses.to(self.device, self.dtype).T
        self._wheels[:, env_ids] = 0
        self._clock[env_ids] = 0.0 if clock is None else clock.to(self.device, torch.float64)
        if self.motion is not None:
            self._planes[..., env_ids] = self.motion.planes(self._clock[env_ids])

    def step(self, linear: Tensor, angular: Tensor) -> Tensor:
        p = self.params
        target = wheel_targets(linear.to(self.dtype), angular.to(self.dtype), p.wheel_separation, dim=0)  # [2, N]
        poses, wheels, first, contact = self._first_contact(self._pose, self._wheels, target)
        # keep the last sub-step pose before the first contact (the start pose if none)
        history = torch.cat((self._pose[:, None], poses), 1)  # [3, K + 1, N]
        self._pose = history[:, first, self._rows]
        self._wheels = torch.where(contact, torch.zeros_like(self._wheels), wheels[:, -1])
        return contact

    def _first_contact(self, pose: Tensor, wheels0: Tensor, target: Tensor) -> tuple[Tensor, ...]:
        """Sub-step poses and wheels, each robot's first contact sub-step and contact flag."""
        poses, wheels, near = self._integrate(pose, wheels0, target)
        times = None
        if self.motion is not None:
            times = self.motion.step_times(self._clock, self.params.substeps, self.params.substep_dt)  # [K, N]
            near = near | self._near_moving(pose, wheels0, target)
            self._clock = times[-1]  # the step's end, where the lidar sees the cylinders
            self._planes = self._moving_planes(self._clock)
        if not self.cull_contacts:
            touching = self._touching(poses[:2], times)  # [K, N]
            contact = touching.any(0)
            return poses, wheels, torch.where(contact, touching.int().argmax(0), self.params.substeps), contact
        first = torch.full((self.num_envs,), self.params.substeps, device=self.device)
        contact = torch.zeros(self.num_envs, dtype=torch.bool, device=self.device)
        if near.any():
            rows = near.nonzero().squeeze(-1)
            touching = self._touching(poses[:2, :, rows], None if times is None else times[:, rows])  # [K, M]
            touched = touching.any(0)
            contact[rows] = touched
            first[rows] = torch.where(touched, touching.int().argmax(0), self.params.substeps)
        return poses, wheels, first, contact

    def _touching(self, positions: Tensor, times: Tensor | None) -> Tensor:
        """[K, M] whether the body at sub-step positions [2, K, M] touches anything (the moving cylinders
        where they are at the sub-steps' ``times`` [K, M]: placed for these robots only, on the CPU the
        few near something)."""
        points = positions.permute(1, 2, 0)
        clearance = self._clearance_subset(points)
        if times is not None:
            clearance = torch.minimum(clearance, self.motion.clearance(points, self.motion.planes(times)))
        return clearance < self.params.body_radius

    def _near_moving(self, pose: Tensor, wheels0: Tensor, target: Tensor) -> Tensor:
        """[N] robots a moving cylinder may reach this step: within the body radius plus both travels
        (the wheels end between where they start and their targets, so neither bounds is exceeded)."""
        p = self.params
        travel = torch.maximum(wheels0.abs(), target.abs()).amax(0).double() * p.control_dt
        reach = self.motion.max_speed * p.control_dt  # the fastest cylinder's step
        return self.motion.clearance(pose[:2].T, self._planes) < p.body_radius + travel + reach + 1e-6

    def _integrate_eager(self, pose: Tensor, wheels0: Tensor, target: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """Sub-step poses [3, K, N] and wheel speeds [2, K, N], and which robots may touch something."""
        p = self.params
        dt = p.substep_dt
        # the commanded speeds are constant over a control step, so the rate-limited ramp has a
        # closed form at every sub-step k: w_k = w_0 + clamp(target - w_0, -k a dt, k a dt)
        reach = self._substep_index * (p.max_wheel_acceleration * dt)  # [K, 1]
        gap = (target - wheels0)[:, None, :]  # [2, 1, N]
        wheels = wheels0[:, None, :] + torch.maximum(torch.minimum(gap, reach), -reach)  # [2, K, N]
        v = wheels.mean(0)  # [K, N]
        w = (wheels[1] - wheels[0]) / p.wheel_separation
        x0, y0, yaw0 = pose
        yaw_after = yaw0 + _running_sum(w * dt)  # heading after each sub-step
        yaw_before = torch.cat((yaw0[None], yaw_after[:-1]), 0)  # Euler: velocity from the old heading
        x = x0 + _running_sum(v * torch.cos(yaw_before) * dt)
        y = y0 + _running_sum(v * torch.sin(yaw_before) * dt)
        poses = torch.stack((x, y, yaw_after))
        # only robots that could reach something need their sub-steps checked: the body moves at
        # most max(|wheel speed|) * control_dt in a step, so the others are culled exactly
        travel = torch.maximum(wheels.abs().amax((0, 1)), wheels0.abs().amax(0)) * p.control_dt
        near = self.geometry.clearance(pose[:2].T) < p.body_radius + travel + 1e-6
        return poses, wheels, near

    def state_dict(self) -> dict[str, Tensor]:
        return {"pose": self._pose.clone(), "wheels": self._wheels.clone(), "clock": self._clock.clone()}

    def load_state_dict(self, state: dict[str, Tensor]) -> None:
        """Checkpoints written before obstacles moved carry no ``clock``: zero, where nothing moves."""
        self._pose = state["pose"].to(self.device, self.dtype).clone()
        self._wheels = state["wheels"].to(self.device, self.dtype).clone()
        clock = state.get("clock", torch.zeros(self.num_envs, dtype=torch.float64))
        self._clock = checked_clock(clock, self.num_envs).to(self.device)
        if self.motion is not None:
            self._planes = self.motion.planes(self._clock)

    def live_rows(self, rows: slice) -> None:
        return None  # its state_dict is the whole state

    def adopt_rows(self, parts: list[object]) -> None:
        pass

    @property
    def obstacle_clock(self) -> Tensor:
        return self._clock

    def poses(self, env_ids: Tensor | None = None) -> Tensor:
        x, y, yaw = self._pose if env_ids is None else self._pose[:, env_ids]
        # built from the rows, so that compiled, the wrap runs vectorised over robots (same numbers)
        return torch.stack((x, y, wrap_angle(yaw))).T

    def scan(self, env_ids: Tensor | None = None) -> Tensor:
        return self.scan_at(self._beams, env_ids)

    def scan_at(self, angles: Tensor, env_ids: Tensor | None = None) -> Tensor:
        """``scan`` with rays at ``angles`` ([R], from the heading) instead of the task's beams: the simulated
        robot's 360-ray LDS-01 scan (tb3rl.bridge.sim_robot) from the same lidar origin."""
        pose, cast = (self._pose, self._cast) if env_ids is None else (self._pose[:, env_ids], self._cast_subset)
        x, y, yaw = pose
        offset = self.params.lidar_offset
        # [B, 2] view of x and y rows (robots innermost, as everywhere in this backend)
        origins = torch.stack((x + offset * torch.cos(yaw), y + offset * torch.sin(yaw))).T
        ranges = cast(origins, yaw[:, None] + angles)
        if self.motion is not None:
            planes = self._planes if env_ids is None else self._planes[..., env_ids]
            ranges = torch.minimum(ranges, self.motion.cast_rays(origins, yaw[:, None] + angles, planes))
        return torch.where(ranges > self.params.lidar_range_max, torch.inf, ranges)


def _running_sum(values: Tensor) -> Tensor:
    """``torch.cumsum(values, 0)``; written out when compiling, where inductor would leave cumsum to ATen.

    ATen's CPU cumsum adds in float64 and rounds each sum, so the written-out sums do too (same numbers).
    """
    if not torch.compiler.is_compiling():
        return torch.cumsum(values, 0)
    total = values[0].double()
    sums = [total]
    for row in values[1:]:
        total = total + row.double()
        sums.append(total)
    return torch.stack(sums).to(values.dtype)
