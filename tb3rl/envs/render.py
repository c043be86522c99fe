"""Pictures of a world: an RGB frame for ``render()`` and trajectory plots (matplotlib, Agg)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle as CirclePatch
from matplotlib.patches import Polygon as PolygonPatch

from tb3rl import robot
from tb3rl.worlds import Circle, Segment, World

OBSTACLE_COLOUR = "#555555"


def frame_limits(world: World, margin: float = 0.04) -> tuple[tuple[float, float], tuple[float, float]]:
    """x and y limits holding the arena and every obstacle whole (walls may lie on or past the
    arena's bounds), plus a margin of the span on each side."""
    points = [p for obstacle in world.obstacles for p in obstacle.vertices()]
    xs = [*world.arena.x, *(x for x, _ in points)]
    ys = [*world.arena.y, *(y for _, y in points)]
    pad = margin * max(max(xs) - min(xs), max(ys) - min(ys))
    return (min(xs) - pad, max(xs) + pad), (min(ys) - pad, max(ys) + pad)


def world_grid(rows: int, columns: int) -> tuple[Figure, Any]:
    """A figure of rows x columns world panels (algorithms x worlds in the report's trajectory figures)."""
    fig = Figure(figsize=(3.6 * columns, 3.8 * rows), dpi=110)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(rows, columns, squeeze=False)


def save_with_outcome_legend(fig: Figure, axes: Any, colours: dict[str, str], out_path: Path) -> Path:
    """One legend of trial outcomes under the panels, then the file."""
    handles = [axes[0][0].plot([], [], color=c, label=k)[0] for k, c in colours.items()]
    fig.legend(handles=handles, loc="lower center", ncol=len(colours), frameon=False)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    fig.savefig(out_path)
    return out_path


def draw_world(
    ax: Axes,
    world: World,
    goals: Sequence[tuple[float, float]] | None = None,
    goal_radius: float | None = None,
    obstacle_time: float | None = None,
) -> list[CirclePatch]:
    """Obstacles to scale, the start pose and (by default) the world's test goals; with
    ``goal_radius``, the circle within which a goal counts as reached, to scale. Moving cylinders stand
    where they are at ``obstacle_time`` (s of their clock); without it, their paths are drawn. Returns
    the patches of the moving cylinders placed at ``obstacle_time`` (none without it)."""
    moving = _draw_moving(ax, world, obstacle_time)
    for obstacle in world.static_obstacles:
        if isinstance(obstacle, Circle):
            ax.add_patch(CirclePatch(obstacle.center, obstacle.radius, color=OBSTACLE_COLOUR))
        elif isinstance(obstacle, Segment) and obstacle.thickness == 0:
            (x0, y0), (x1, y1) = obstacle.start, obstacle.end
            ax.plot([x0, x1], [y0, y1], color=OBSTACLE_COLOUR, linewidth=2)
        else:
            ax.add_patch(PolygonPatch(obstacle.vertices(), closed=True, color=OBSTACLE_COLOUR))
    start = world.start
    ax.plot(start.x, start.y, marker="o", color="tab:blue", markersize=6, zorder=5)
    ax.arrow(start.x, start.y, 0.2 * math.cos(start.yaw), 0.2 * math.sin(start.yaw), width=0.02, color="tab:blue")
    for i, (gx, gy) in enumerate(world.test_goals if goals is None else goals):
        ax.add_patch(CirclePatch((gx, gy), 0.05, color="tab:red", zorder=5))
        if goal_radius is not None:
            ax.add_patch(CirclePatch((gx, gy), goal_radius, fill=False, linestyle="--", color="tab:red", zorder=5))
        if goals is None:
            ax.annotate(f"G{i + 1}", (gx, gy), textcoords="offset points", xytext=(6, 6), color="tab:red")
    x_limits, y_limits = frame_limits(world)
    ax.set_xlim(*x_limits)
    ax.set_ylim(*y_limits)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return moving


def _draw_moving(ax: Axes, world: World, obstacle_time: float | None) -> list[CirclePatch]:
    """Moving cylinders at ``obstacle_time`` (their patches), or (None) each one's path, dashed, and
    where it stands at time 0."""
    if not world.moving:
        return []
    motion = _motion(world)
    if obstacle_time is not None:
        return [
            ax.add_patch(CirclePatch(center, circle.radius, color=OBSTACLE_COLOUR))
            for center, circle in zip(_centers(motion, obstacle_time), world.moving, strict=True)
        ]
    tracks = motion.tracks(2000).numpy()  # [T, M, 2]
    for m, circle in enumerate(world.moving):
        track = tracks[:, m]
        ax.plot(track[:, 0], track[:, 1], color=OBSTACLE_COLOUR, linestyle="--", linewidth=0.8)
        ax.add_patch(CirclePatch(circle.center, circle.radius, color=OBSTACLE_COLOUR, alpha=0.35))
    return []


def _motion(world: World) -> Any:
    from tb3rl.sim.motion import ObstacleMotion  # torch: loaded only for worlds that need it

    return ObstacleMotion.from_world(world)


def _centers(motion: Any, obstacle_time: float) -> list[tuple[float, float]]:
    import torch

    return [tuple(center) for center in motion.centers(torch.tensor(float(obstacle_time))).tolist()]


class FrameRenderer:
    """RGB frames [H, W, 3] of one world and goal: the world is drawn and laid out once, and each
    frame redraws only the robot, its lidar beams and the moving cylinders over that background
    (matplotlib's blitting), because laying out and drawing the whole figure was most of a GIF's
    cost (benchmarks/README.md, "Evaluation videos")."""

    def __init__(
        self,
        world: World,
        goal: Sequence[float],
        size_px: int = 400,
        goal_radius: float | None = None,
        moving_at_times: bool = False,
    ) -> None:
        """``moving_at_times``: moving cylinders where each frame's ``obstacle_time`` puts them (else
        their paths, drawn once)."""
        self.fig = Figure(figsize=(size_px / 100, size_px / 100), dpi=100)
        self.canvas = FigureCanvasAgg(self.fig)
        ax = self.ax = self.fig.add_subplot()
        at = 0.0 if moving_at_times and world.moving else None
        self.moving = draw_world(ax, world, goals=[tuple(goal)], goal_radius=goal_radius, obstacle_time=at)
        self.motion = _motion(world) if self.moving else None
        self.beams = LineCollection([], colors="tab:orange", linewidths=0.6)
        ax.add_collection(self.beams, autolim=False)
        self.body = ax.add_patch(CirclePatch((0.0, 0.0), robot.BODY_RADIUS, color="tab:green", zorder=6))
        (self.heading,) = ax.plot([], [], color="black", zorder=7)
        self.dynamic = [self.beams, *self.moving, self.body, self.heading]
        for artist in self.dynamic:
            artist.set_animated(True)  # left out of the background
        self.fig.tight_layout(pad=0.4)  # the axis labels inside the frame
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(self.fig.bbox)

    def frame(
        self, pose: Sequence[float], ranges: Sequence[float] | None = None, obstacle_time: float | None = None
    ) -> np.ndarray:
        """The robot at ``pose`` (x, y, yaw) with its beams of ``ranges``; the moving cylinders at
        ``obstacle_time`` when the renderer places them."""
        x, y, yaw = (float(v) for v in pose)
        segments = []
        if ranges is not None:
            ox = x + robot.LIDAR_MOUNT_OFFSET * math.cos(yaw)
            oy = y + robot.LIDAR_MOUNT_OFFSET * math.sin(yaw)
            for angle, r in zip(robot.beam_angles(len(ranges)), ranges, strict=True):
                a = yaw + angle
                segments.append([(ox, oy), (ox + float(r) * math.cos(a), oy + float(r) * math.sin(a))])
        self.beams.set_segments(segments)
        if self.motion is not None:
            centers = _centers(self.motion, 0.0 if obstacle_time is None else obstacle_time)
            for patch, center in zip(self.moving, centers, strict=True):
                patch.set_center(center)
        self.body.set_center((x, y))
        self.heading.set_data([x, x + 0.15 * math.cos(yaw)], [y, y + 0.15 * math.sin(yaw)])
        self.canvas.restore_region(self.background)
        for artist in self.dynamic:
            self.ax.draw_artist(artist)
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()


def render_frame(
    world: World,
    pose: Sequence[float],
    goal: Sequence[float],
    ranges: Sequence[float] | None = None,
    size_px: int = 400,
    goal_radius: float | None = None,
    obstacle_time: float | None = None,
) -> np.ndarray:
    """An RGB array [H, W, 3] of the arena, obstacles (moving ones at ``obstacle_time``, else their
    paths), robot, lidar beams and goal (its radius to scale)."""
    renderer = FrameRenderer(world, goal, size_px, goal_radius, moving_at_times=obstacle_time is not None)
    return renderer.frame(pose, ranges, obstacle_time)


def plot_trajectories(
    world: World,
    trajectories: Sequence[np.ndarray],
    path: str | Path,
    outcomes: Sequence[str] | None = None,
    title: str = "",
    goal_radius: float | None = None,
) -> Path:
    """Save the trajectories ([T, >=2] arrays of x, y) drawn over the world; colour by outcome."""
    colours = {"success": "tab:green", "collision": "tab:red", "timeout": "tab:orange"}
    fig = Figure(figsize=(5, 5), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    draw_world(ax, world, goal_radius=goal_radius)
    for i, trajectory in enumerate(trajectories):
        outcome = outcomes[i] if outcomes is not None else "success"
        ax.plot(
            trajectory[:, 0],
            trajectory[:, 1],
            color=colours.get(outcome, "tab:gray"),
            linewidth=0.8,
            alpha=0.6,
        )
    handles = [ax.plot([], [], color=c, label=k)[0] for k, c in colours.items()]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=3, fontsize=7, frameon=False)
    if title:
        ax.set_title(title)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, bbox_inches="tight")
    return path


def save_trial_gif(
    world: World,
    poses: Sequence[Sequence[float]],
    observations: Sequence[Sequence[float]],
    goal: Sequence[float],
    path: str | Path,
    frame_seconds: float,
    goal_radius: float | None = None,
    clocks: Sequence[float] | None = None,
) -> Path:
    """One episode as an animated GIF (Pillow): the robot, its lidar beams (the observation's first
    readings; the last two are heading and distance), the goal and the moving cylinders where each
    frame's obstacle clock (``clocks``, s) puts them, a frame per control step."""
    from PIL import Image

    times = [None] * len(poses) if clocks is None or not world.moving else list(clocks)
    renderer = FrameRenderer(world, goal, 400, goal_radius, moving_at_times=clocks is not None)
    frames = [
        Image.fromarray(renderer.frame(list(map(float, pose)), list(map(float, observation[:-2])), time))
        for pose, observation, time in zip(poses, observations, times, strict=True)
    ]
    path = Path(path)
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=round(1000 * frame_seconds), loop=0)
    return path
