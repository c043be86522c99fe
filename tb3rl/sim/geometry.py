"""Batched closed-form geometry of a world: ray casts and signed clearance, in PyTorch.

Every primitive of a world reduces to boundary segments (boxes, polygons and thick walls are
closed loops of them) and circles, so two closed forms cover all shapes: ray versus segment and
ray versus circle. The same code serves the vectorised simulator, goal sampling and world
validation, which keeps them consistent by construction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch
from torch import Tensor

if TYPE_CHECKING:
    from tb3rl.worlds import World


LOOP_THRESHOLD = 2048
"""Below this many rays (or points) one broadcast over all primitives is fastest (fewest kernel
launches); above it, looping over primitives keeps temporaries cache-sized and measured 2-3x
faster at 4096 environments (benchmarks/env_throughput.py). Both paths are tested to agree."""

_PARALLEL_EPS = 1e-12


def _cross(ax: Tensor, ay: Tensor, bx: Tensor, by: Tensor) -> Tensor:
    return ax * by - ay * bx


@dataclass
class WorldGeometry:
    segments: Tensor  # [S, 4] as x0, y0, x1, y1
    owners: Tensor  # [S] index of the closed shape a segment bounds, -1 for an open wall
    circles: Tensor  # [C, 3] as cx, cy, r
    num_closed: int
    hidden: Tensor | None = None  # [S] bool: faces ray casts skip (see hide_back_faces); None skips none

    @classmethod
    def from_world(
        cls, world: World, device: torch.device | str = "cpu", dtype: torch.dtype = torch.float64
    ) -> WorldGeometry:
        segments, owners, circles = world.primitives()
        return cls(
            segments=torch.tensor(segments, dtype=dtype, device=device).reshape(-1, 4),
            owners=torch.tensor(owners, dtype=torch.long, device=device),
            circles=torch.tensor(circles, dtype=dtype, device=device).reshape(-1, 3),
            num_closed=(max(owners) + 1) if owners else 0,
        )

    def to(self, device: torch.device | str, dtype: torch.dtype) -> WorldGeometry:
        return WorldGeometry(
            self.segments.to(device, dtype),
            self.owners.to(device),
            self.circles.to(device, dtype),
            self.num_closed,
            None if self.hidden is None else self.hidden.to(device),
        )

    def __post_init__(self) -> None:
        # plain floats for the per-primitive loops (see LOOP_THRESHOLD)
        self._segment_list = [tuple(row) for row in self.segments.tolist()]
        self._owner_list = self.owners.tolist()
        self._circle_list = [tuple(row) for row in self.circles.tolist()]
        # the faces ray casts test (all of them unless hide_back_faces dropped some)
        visible = torch.ones(len(self._segment_list), dtype=torch.bool) if self.hidden is None else ~self.hidden.cpu()
        self._ray_segments = self.segments[visible.to(self.segments.device)]
        self._ray_segment_list = [row for row, keep in zip(self._segment_list, visible.tolist(), strict=True) if keep]

    # ------------------------------------------------------------------ culling

    def hide_back_faces(self, x: tuple[float, float], y: tuple[float, float]) -> WorldGeometry:
        """This geometry with ray casts skipping the faces no ray from inside the box x, y can hit first.

        A ray from outside a closed shape enters it through a face it sees from the front, so a
        face whose outward side turns away from every point of the box is never the nearest hit:
        in the first two worlds 12 of the 16 wall faces (all but the inner ones). Distances and
        inside tests still use every face. Valid only while every ray starts inside the box.
        """
        segments = self.segments.double()
        px, py, qx, qy = segments.unbind(-1)
        owners = self.owners.clamp_min(0)
        # shoelace: a loop with positive signed area runs counter-clockwise, its outside on the right
        twice_area = torch.where(self.owners >= 0, px * qy - qx * py, 0.0)
        area = torch.zeros(max(self.num_closed, 1), dtype=torch.float64).index_add_(0, owners, twice_area)
        turn = torch.where(area[owners] > 0, 1.0, -1.0)
        normal_x, normal_y = turn * (qy - py), turn * (px - qx)  # outward, unnormalised
        corners = torch.tensor([[x[0], y[0]], [x[0], y[1]], [x[1], y[0]], [x[1], y[1]]], dtype=torch.float64)
        facing = (corners[:, None, 0] - px) * normal_x + (corners[:, None, 1] - py) * normal_y  # [4, S]
        hidden = (self.owners >= 0) & (facing.amax(0) <= 0)
        return WorldGeometry(self.segments, self.owners, self.circles, self.num_closed, hidden)

    def encloses(self, x: tuple[float, float], y: tuple[float, float], gap: float, spacing: float = 0.005) -> bool:
        """Whether every point of the box's outline lies inside a shape or within ``gap`` of a surface.

        Then nothing that keeps ``gap`` from every surface can cross the outline: it stays in the box.
        Sampled every ``spacing`` m; a point between samples is at most ``spacing / 2`` farther.
        """
        corners = [(x[0], y[0]), (x[1], y[0]), (x[1], y[1]), (x[0], y[1])]
        points = []
        for (ax, ay), (bx, by) in zip(corners, corners[1:] + corners[:1], strict=True):
            count = max(2, math.ceil(math.hypot(bx - ax, by - ay) / spacing) + 1)
            start, end = torch.tensor([ax, ay], dtype=torch.float64), torch.tensor([bx, by], dtype=torch.float64)
            points.append(torch.lerp(start, end, torch.linspace(0, 1, count, dtype=torch.float64)[:, None]))
        outline = torch.cat(points).to(self.segments.device, self.segments.dtype)
        return bool((self.clearance(outline) < gap - spacing / 2).all())

    # ------------------------------------------------------------------ rays

    def cast_rays(self, origins: Tensor, angles: Tensor) -> Tensor:
        """Distance along each ray to the nearest surface, ``inf`` where nothing is hit.

        ``origins`` is [B, 2], ``angles`` [B, R] (world frame); returns [B, R].
        """
        if angles.numel() < LOOP_THRESHOLD:
            return self._cast_rays_broadcast(origins, angles)
        return self._cast_rays_looped(origins, angles)

    def _cast_rays_looped(self, origins: Tensor, angles: Tensor) -> Tensor:
        """One primitive at a time: [R, B] temporaries that stay in cache.

        Rays are laid out beam-major, robots innermost, where compiled kernels vectorise (24 beams
        innermost fill one and a half vector registers); the result is the [B, R] view of that.
        """
        dx, dy = torch.cos(angles.T), torch.sin(angles.T)  # [R, B]
        ox, oy = origins[:, 0], origins[:, 1]  # [B]
        best = torch.full_like(dx, float("inf"))
        for px, py, qx, qy in self._ray_segment_list:
            # o + t d = p + s e: Cramer's rule; parallel rays divide by zero and fail the tests
            ex, ey = qx - px, qy - py
            fx, fy = px - ox, py - oy  # [B]
            denom = dx * ey - dy * ex
            t = (fx * ey - fy * ex) / denom
            s = _cross(fx, fy, dx, dy) / denom
            hit = (t >= 0) & (s >= 0) & (s <= 1) & (t < best)
            best = torch.where(hit, t, best)
        for cx, cy, r in self._circle_list:
            fx, fy = ox - cx, oy - cy  # [B]
            b = dx * fx + dy * fy  # [R, B]
            t = -b - torch.sqrt(b * b - (fx * fx + fy * fy - r * r))  # nan where the ray misses
            best = torch.where((t >= 0) & (t < best), t, best)
        return best.T

    # ------------------------------------------------------------------ distances (signed)

    def clearance(self, points: Tensor) -> Tensor:
        """Signed distance from each point to the nearest surface: negative inside a shape.

        ``points`` is [..., 2]; returns [...]. Open walls have no inside.
        """
        if points[..., 0].numel() < LOOP_THRESHOLD:
            return self._clearance_broadcast(points)
        return self._clearance_looped(points)

    def _clearance_looped(self, points: Tensor) -> Tensor:
        """One primitive at a time (see cast_rays)."""
        x, y = points[..., 0], points[..., 1]
        distance = torch.full_like(x, float("inf"))
        parity = [torch.zeros_like(x, dtype=torch.bool) for _ in range(self.num_closed)]
        for (px, py, qx, qy), owner in zip(self._segment_list, self._owner_list, strict=True):
            ex, ey = qx - px, qy - py
            wx, wy = x - px, y - py
            along = ((wx * ex + wy * ey) / (ex * ex + ey * ey)).clamp(0, 1)
            distance = torch.minimum(distance, torch.hypot(wx - along * ex, wy - along * ey))
            if owner >= 0 and py != qy:
                # crossing-number test with a ray towards +x
                straddles = (py > y) != (qy > y)
                parity[owner] ^= straddles & (x < px + (y - py) * ex / ey)
        inside = torch.zeros_like(x, dtype=torch.bool)
        for odd in parity:
            inside |= odd
        for cx, cy, r in self._circle_list:
            gap = torch.hypot(x - cx, y - cy) - r
            inside |= gap < 0
            distance = torch.minimum(distance, gap.abs())
        return torch.where(inside, -distance, distance)

    # ------------------------------------------------------------------ small-batch versions

    def _cast_rays_broadcast(self, origins: Tensor, angles: Tensor) -> Tensor:
        """All rays against all primitives at once: [B, R, S] temporaries, few kernel launches."""
        dx, dy = torch.cos(angles), torch.sin(angles)  # [B, R]
        ox, oy = origins[:, 0:1], origins[:, 1:2]  # [B, 1]
        best = torch.full_like(angles, float("inf"))
        if self._ray_segments.shape[0]:
            px, py, qx, qy = self._ray_segments.unbind(-1)  # [S]
            ex, ey = qx - px, qy - py
            fx, fy = (px - ox)[:, None, :], (py - oy)[:, None, :]  # [B, 1, S]
            dxs, dys = dx[..., None], dy[..., None]  # [B, R, 1]
            denom = _cross(dxs, dys, ex, ey)  # [B, R, S]
            safe = torch.where(denom.abs() > _PARALLEL_EPS, denom, torch.ones_like(denom))
            t = _cross(fx, fy, ex, ey) / safe
            s = _cross(fx, fy, dxs, dys) / safe
            hit = (denom.abs() > _PARALLEL_EPS) & (t >= 0) & (s >= 0) & (s <= 1)
            best = torch.minimum(best, torch.where(hit, t, torch.inf).amin(-1))
        if self.circles.shape[0]:
            cx, cy, r = self.circles.unbind(-1)  # [C]
            fx, fy = (ox - cx)[:, None, :], (oy - cy)[:, None, :]  # [B, 1, C]
            b = dx[..., None] * fx + dy[..., None] * fy  # [B, R, C]
            disc = b * b - (fx * fx + fy * fy - r * r)
            t = -b - torch.sqrt(disc.clamp_min(0))
            hit = (disc >= 0) & (t >= 0)
            best = torch.minimum(best, torch.where(hit, t, torch.inf).amin(-1))
        return best

    def _clearance_broadcast(self, points: Tensor) -> Tensor:
        """All points against all primitives at once (few kernel launches)."""
        shape = points.shape[:-1]
        flat = points.reshape(-1, 2)
        x, y = flat[:, 0:1], flat[:, 1:2]  # [P, 1]
        distance = torch.full((flat.shape[0],), float("inf"), dtype=flat.dtype, device=flat.device)
        inside = torch.zeros(flat.shape[0], dtype=torch.bool, device=flat.device)
        if self.segments.shape[0]:
            px, py, qx, qy = self.segments.unbind(-1)
            ex, ey = qx - px, qy - py
            wx, wy = x - px, y - py  # [P, S]
            along = ((wx * ex + wy * ey) / (ex * ex + ey * ey)).clamp(0, 1)
            distance = torch.hypot(wx - along * ex, wy - along * ey).amin(-1)
            if self.num_closed:
                straddles = (py > y) != (qy > y)
                x_cross = px + (y - py) * ex / torch.where(ey == 0, torch.ones_like(ey), ey)
                crossing = (straddles & (x < x_cross) & (self.owners >= 0)).to(flat.dtype)
                owner_onehot = torch.nn.functional.one_hot(self.owners.clamp_min(0), self.num_closed)
                counts = crossing @ owner_onehot.to(flat.dtype)  # [P, K]
                inside = (counts.round().long() % 2 == 1).any(-1)
        if self.circles.shape[0]:
            cx, cy, r = self.circles.unbind(-1)
            centre_distance = torch.hypot(x - cx, y - cy)  # [P, C]
            circle_gap = (centre_distance - r).amin(-1)
            inside |= circle_gap < 0
            distance = torch.minimum(distance, circle_gap.abs())
        return torch.where(inside, -distance, distance).reshape(shape)

    def clearance_of(self, point: tuple[float, float]) -> float:
        return float(self.clearance(torch.tensor([point], dtype=self.segments.dtype, device=self.segments.device))[0])
