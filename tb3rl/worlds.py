"""Worlds: an arena, a start pose, goal regions and a list of tagged obstacles.

A world is plain data, loaded from YAML (``conf/world/<name>.yaml`` or any path) and checked
by :func:`parse_world`, which rejects a bad file with a one-line :class:`WorldError` naming the
offending entry. Geometry (distances, ray casts) lives in :mod:`tb3rl.sim.geometry`; a world
turns itself into the segments and circles those functions take with :meth:`World.primitives`.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tb3rl import robot
from tb3rl.errors import UserInputError, shown
from tb3rl.files import parse_yaml, read_regular_text
from tb3rl.resources import conf_dir

# what a world may ask for: the simulator's cost grows with obstacles, its buffers with the arena
MAX_WORLD_FILE_BYTES = 1 << 20
MAX_OBSTACLES = 1000
MAX_ARENA_SIDE = 1000.0  # m
OBSTACLE_SPEEDS = (1e-4, 5.0)  # m/s a moving cylinder's centre may go (the Burger drives at most 0.22)
MAX_MOTION_START = 1e6  # s: an obstacle clock's start
WORLD_DIR = conf_dir() / "world"  # == tb3rl.config.CONF_DIR / "world"
"""The built-in worlds are the Hydra ``world`` group, so Hydra and Gymnasium read the same files."""


FILE_OPTION = "file"  # conf/world/file.yaml: not a world, the group option of a world read from a path


class WorldError(UserInputError):
    """A world file is malformed or geometrically impossible."""


Point = tuple[float, float]


@dataclass(frozen=True)
class Rotation:
    """Turning about ``about`` at ``rate`` rad/s, counter-clockwise positive (ROBOTIS stage 3's group:
    give each of its cylinders the same rotation)."""

    about: Point
    rate: float
    kind: str = "rotate"


@dataclass(frozen=True)
class WaypointLoop:
    """From the obstacle's centre through ``points`` and back to the centre at ``speed`` m/s, again and
    again (ROBOTIS stage 4, ROS 2)."""

    points: tuple[Point, ...]
    speed: float
    kind: str = "waypoints"

    def vertices(self, start: Point) -> list[Point]:
        """The closed path from ``start``, without repeated points (a zero-length leg has no direction)."""
        path = [start]
        for point in (*self.points, start):
            if point != path[-1]:
                path.append(point)
        return path


Motion = Rotation | WaypointLoop


@dataclass(frozen=True)
class KeepOut:
    """A square no training goal is drawn in: within ``half`` m of ``center`` on both axes."""

    center: Point
    half: float


@dataclass(frozen=True)
class GoalRule:
    """How training goals are drawn (the test protocol's are ``test_goals``): uniform in the goal region
    with ``env.goal_clearance`` from obstacles and, if set, at least ``min_separation`` m from the robot's
    previous goal; or, with ``points``, one of those, never the previous one twice in a row unless
    ``repeat`` (ROBOTIS stage 4's lists).

    ROBOTIS ROS 1 stages 1-3 draw on a ``grid`` (0.1 m: randrange(-12, 13) / 10), reject goals in
    ``keep_out`` squares (0.4 m about the cylinders' and the start's places) and goals within
    ``min_axis_separation`` (1 m) of the previous goal on both axes, and give every robot the same
    ``first`` goal (0.6, 0)."""

    min_separation: float = 0.0
    points: tuple[Point, ...] = ()
    repeat: bool = False
    grid: float = 0.0  # 0: anywhere in the region
    keep_out: tuple[KeepOut, ...] = ()
    min_axis_separation: float = 0.0
    first: Point | None = None

    @property
    def uses_previous(self) -> bool:
        """Whether a robot's next goal depends on its previous one (or on whether it had one)."""
        return bool(self.points) or self.min_separation > 0 or self.min_axis_separation > 0 or self.first is not None

    def named_points(self) -> list[tuple[str, Point]]:
        """The rule's own goals, named as in the world file, for the world's checks."""
        named = [(f"goals.points[{i}]", goal) for i, goal in enumerate(self.points)]
        return named + ([("goals.first", self.first)] if self.first is not None else [])


@dataclass(frozen=True)
class Circle:
    """A cylinder; with a ``motion`` its centre is where it stands at obstacle time 0 (tb3rl.sim.motion)."""

    center: Point
    radius: float
    kind: str = "circle"
    motion: Motion | None = None

    def vertices(self) -> list[Point]:
        """Corners of the box every position of the circle lies in (its whole path if it moves)."""
        r = self.radius
        if isinstance(self.motion, Rotation):
            (ax, ay), (cx, cy) = self.motion.about, self.center
            orbit = math.hypot(cx - ax, cy - ay) + r
            return [(ax - orbit, ay - orbit), (ax + orbit, ay + orbit)]
        path = self.motion.vertices(self.center) if self.motion is not None else [self.center]
        xs, ys = [x for x, _ in path], [y for _, y in path]
        return [(min(xs) - r, min(ys) - r), (max(xs) + r, max(ys) + r)]


@dataclass(frozen=True)
class Box:
    """A solid rectangle: ``size`` is (length along its yaw, width); yaw in degrees, as in SDF."""

    center: Point
    size: Point
    yaw_deg: float = 0.0
    kind: str = "box"

    def vertices(self) -> list[Point]:
        cx, cy = self.center
        hl, hw = self.size[0] / 2, self.size[1] / 2
        c, s = math.cos(math.radians(self.yaw_deg)), math.sin(math.radians(self.yaw_deg))
        corners = [(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)]
        return [(cx + c * x - s * y, cy + s * x + c * y) for x, y in corners]


@dataclass(frozen=True)
class Polygon:
    """A solid simple polygon (convex or not), vertices in order."""

    points: tuple[Point, ...]
    kind: str = "polygon"

    def vertices(self) -> list[Point]:
        return list(self.points)


@dataclass(frozen=True)
class Segment:
    """A wall from ``start`` to ``end``; ``thickness`` 0 is an infinitely thin wall."""

    start: Point
    end: Point
    thickness: float = 0.0
    kind: str = "segment"

    def as_box(self) -> Box:
        (x0, y0), (x1, y1) = self.start, self.end
        length = math.hypot(x1 - x0, y1 - y0)
        yaw = math.degrees(math.atan2(y1 - y0, x1 - x0))
        return Box(center=((x0 + x1) / 2, (y0 + y1) / 2), size=(length, self.thickness), yaw_deg=yaw)

    def vertices(self) -> list[Point]:
        return self.as_box().vertices() if self.thickness > 0 else [self.start, self.end]


Obstacle = Circle | Box | Polygon | Segment


def moves(obstacle: Obstacle) -> bool:
    return isinstance(obstacle, Circle) and obstacle.motion is not None


@dataclass(frozen=True)
class Bounds:
    x: Point
    y: Point

    def contains(self, point: Point, margin: float = 0.0) -> bool:
        px, py = point
        eps = 1e-9
        return (
            self.x[0] + margin - eps <= px <= self.x[1] - margin + eps
            and self.y[0] + margin - eps <= py <= self.y[1] - margin + eps
        )

    def __str__(self) -> str:
        return f"x [{self.x[0]:g}, {self.x[1]:g}], y [{self.y[0]:g}, {self.y[1]:g}]"


@dataclass(frozen=True)
class Pose:
    x: float
    y: float
    yaw: float  # radians

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.yaw)


@dataclass(frozen=True)
class World:
    name: str
    arena: Bounds
    start: Pose
    goal_region: Bounds
    test_goals: tuple[Point, ...]
    obstacles: tuple[Obstacle, ...]
    description: str = ""
    paper_episodes: int | None = None  # the paper's training budget in this world (3000 / 5000 / 5000)
    # the moving obstacles' clock at an episode's start, s: uniform in [low, high) per episode (seeded), or
    # fixed where low == high; ROBOTIS's obstacles keep moving between episodes, so their phase varies
    motion_start: Point = (0.0, 0.0)
    goals: GoalRule = GoalRule()

    @property
    def moving(self) -> tuple[Circle, ...]:
        """The obstacles that move (tb3rl.sim.motion places them at any time)."""
        return tuple(o for o in self.obstacles if moves(o))

    @property
    def static_obstacles(self) -> tuple[Obstacle, ...]:
        """The obstacles that stand still: the static geometry, pymunk's static body, the drawn walls."""
        return tuple(o for o in self.obstacles if not moves(o))

    def primitives(self) -> tuple[list[tuple[float, float, float, float]], list[int], list[Point | float]]:
        """The static obstacles' boundary segments, the closed shape each belongs to (-1: open wall) and
        circles.

        Returns ``(segments, owners, circles)`` with segments as (x0, y0, x1, y1) and circles
        as (cx, cy, r); boxes, thick walls and polygons become closed loops of segments.
        """
        segments: list[tuple[float, float, float, float]] = []
        owners: list[int] = []
        circles: list = []
        closed = 0
        for obstacle in self.static_obstacles:  # the moving ones: tb3rl.sim.motion places them
            if isinstance(obstacle, Circle):
                circles.append((*obstacle.center, obstacle.radius))
                continue
            if isinstance(obstacle, Segment) and obstacle.thickness == 0:
                segments.append((*obstacle.start, *obstacle.end))
                owners.append(-1)
                continue
            loop = obstacle.vertices()
            for a, b in zip(loop, loop[1:] + loop[:1], strict=True):
                segments.append((*a, *b))
                owners.append(closed)
            closed += 1
        return segments, owners, circles


# ----------------------------------------------------------------------------- parsing

_TOP_KEYS = {
    "name",
    "description",
    "arena",
    "start",
    "goal_region",
    "test_goals",
    "obstacles",
    "paper_episodes",
    "motion_start_s",
    "goals",
}
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")  # it names folders, table rows and figure titles
_NAME_TEXT = "a name of letters, digits, '_', '.' or '-' (up to 64, starting with a letter or digit)"
_OPTIONAL_TOP_KEYS = {"description", "paper_episodes", "motion_start_s", "goals"}
_SHAPE_KEYS = {
    "circle": {"kind", "center", "radius", "motion"},
    "box": {"kind", "center", "size", "yaw_deg"},
    "polygon": {"kind", "points"},
    "segment": {"kind", "start", "end", "thickness"},
}


def _check_keys(where: str, data: Mapping[str, Any], allowed: set[str], required: set[str]) -> None:
    unknown = sorted((set(data) - allowed), key=str)
    if unknown:
        raise WorldError(f"{where}: unknown key {shown(unknown[0])} (expected one of {sorted(allowed)})")
    missing = sorted(required - set(data))
    if missing:
        raise WorldError(f"{where}: missing key '{missing[0]}'")


def _number(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise WorldError(f"{where}: expected a number, got {shown(value)}")
    if not math.isfinite(value):
        raise WorldError(f"{where}: expected a finite number, got {value}")
    return float(value)


def _point(where: str, value: Any) -> Point:
    if not isinstance(value, Sequence) or isinstance(value, str) or len(value) != 2:
        raise WorldError(f"{where}: expected a point [x, y], got {shown(value)}")
    return (_number(where, value[0]), _number(where, value[1]))


def _interval(where: str, value: Any) -> Point:
    low, high = _point(where, value)
    if not low < high:
        raise WorldError(f"{where}: expected [low, high] with low < high, got {[low, high]}")
    return (low, high)


def _bounds(where: str, value: Any) -> Bounds:
    if not isinstance(value, Mapping):
        raise WorldError(f"{where}: expected a mapping with keys x and y, got {shown(value)}")
    _check_keys(where, value, {"x", "y"}, {"x", "y"})
    return Bounds(x=_interval(f"{where}.x", value["x"]), y=_interval(f"{where}.y", value["y"]))


def _positive(where: str, value: Any, allow_zero: bool = False) -> float:
    number = _number(where, value)
    if number < 0 or (number == 0 and not allow_zero):
        expected = "a non-negative" if allow_zero else "a positive"
        raise WorldError(f"{where}: expected {expected} size, got {number:g}")
    return number


def _obstacle(where: str, data: Any) -> Obstacle:
    if not isinstance(data, Mapping) or "kind" not in data:
        raise WorldError(f"{where}: expected a mapping with a 'kind' key, got {shown(data)}")
    kind = data["kind"]
    if kind not in _SHAPE_KEYS:
        raise WorldError(f"{where}: unknown shape kind {shown(kind)} (expected one of {sorted(_SHAPE_KEYS)})")
    allowed = _SHAPE_KEYS[kind]
    if "motion" in data and kind != "circle":
        raise WorldError(f"{where}.motion: only circles move, not a {kind}")
    optional = {"yaw_deg", "thickness", "motion"}
    _check_keys(where, data, allowed, allowed - optional)
    if kind == "circle":
        motion = _motion(f"{where}.motion", data["motion"]) if "motion" in data else None
        center = _point(f"{where}.center", data["center"])
        if isinstance(motion, WaypointLoop) and len(motion.vertices(center)) < 2:
            raise WorldError(f"{where}.motion.points: the path has no length (every waypoint is the centre)")
        if isinstance(motion, Rotation):
            orbit = math.hypot(center[0] - motion.about[0], center[1] - motion.about[1])
            if orbit == 0:
                raise WorldError(f"{where}.motion.about: the centre itself; a cylinder turning on the spot stays put")
            _check_speed(f"{where}.motion.rate (times the orbit's {orbit:g} m)", abs(motion.rate) * orbit)
        return Circle(center, _positive(f"{where}.radius", data["radius"]), motion=motion)
    if kind == "box":
        size = _point(f"{where}.size", data["size"])
        _positive(f"{where}.size", size[0])
        _positive(f"{where}.size", size[1])
        return Box(
            _point(f"{where}.center", data["center"]),
            size,
            _number(f"{where}.yaw_deg", data.get("yaw_deg", 0.0)),
        )
    if kind == "polygon":
        points = data["points"]
        if not isinstance(points, Sequence) or len(points) < 3:
            raise WorldError(f"{where}.points: expected at least 3 points, got {shown(points)}")
        return Polygon(tuple(_point(f"{where}.points[{i}]", p) for i, p in enumerate(points)))
    start, end = _point(f"{where}.start", data["start"]), _point(f"{where}.end", data["end"])
    if start == end:
        raise WorldError(f"{where}: a segment needs distinct start and end, got {list(start)} twice")
    return Segment(start, end, _positive(f"{where}.thickness", data.get("thickness", 0.0), allow_zero=True))


_MOTION_KEYS = {"rotate": {"kind", "about", "rate"}, "waypoints": {"kind", "points", "speed"}}


def _motion(where: str, data: Any) -> Motion:
    """A circle's motion: ``{kind: rotate, about: [x, y], rate: rad/s}`` or ``{kind: waypoints, points:
    [[x, y], ...], speed: m/s}``."""
    if not isinstance(data, Mapping) or data.get("kind") not in _MOTION_KEYS:
        kind = data.get("kind") if isinstance(data, Mapping) else data
        raise WorldError(f"{where}: unknown motion kind {shown(kind)} (expected one of {sorted(_MOTION_KEYS)})")
    _check_keys(where, data, _MOTION_KEYS[data["kind"]], _MOTION_KEYS[data["kind"]])
    if data["kind"] == "rotate":
        rate = _number(f"{where}.rate", data["rate"])
        if rate == 0:
            raise WorldError(f"{where}.rate: expected a non-zero turning rate in rad/s, got 0")
        return Rotation(_point(f"{where}.about", data["about"]), rate)
    points = data["points"]
    if not isinstance(points, Sequence) or isinstance(points, str) or not points:
        raise WorldError(f"{where}.points: expected a non-empty list of [x, y] waypoints, got {shown(points)}")
    speed = _number(f"{where}.speed", data["speed"])
    if speed <= 0:
        raise WorldError(f"{where}.speed: expected a positive speed in m/s, got {speed:g}")
    _check_speed(f"{where}.speed", speed)
    return WaypointLoop(tuple(_point(f"{where}.points[{i}]", p) for i, p in enumerate(points)), speed)


def _check_speed(where: str, speed: float) -> None:
    low, high = OBSTACLE_SPEEDS
    if not low <= speed <= high:
        raise WorldError(f"{where}: a cylinder speed of {speed:g} m/s, expected {low:g} to {high:g} m/s")


def _motion_start(where: str, value: Any) -> Point:
    """``motion_start_s``: a number (every episode's clock starts there) or [low, high] (uniform)."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        start = _number(where, value)
        low = high = start
    else:
        low, high = _interval(where, value)
    if low < 0 or high > MAX_MOTION_START:
        raise WorldError(f"{where}: expected times from 0 to {MAX_MOTION_START:g} s, got {shown(value)}")
    return (low, high)


def _goal_rule(where: str, data: Any) -> GoalRule:
    """``goals``: how training goals are drawn (GoalRule): in the region (``min_separation``, ``grid``,
    ``keep_out``, ``min_axis_separation``, ``first``), or from a list (``points``, ``repeat``)."""
    if not isinstance(data, Mapping):
        raise WorldError(f"{where}: expected a mapping with min_separation, or points and repeat")
    region_keys = {"min_separation", "grid", "keep_out", "min_axis_separation", "first"}
    _check_keys(where, data, region_keys | {"points", "repeat"}, set())
    if "points" in data and region_keys & set(data):
        key = sorted(region_keys & set(data))[0]
        raise WorldError(f"{where}: {key} applies to goals drawn in the region, not to a list of points")
    if "repeat" in data and not isinstance(data["repeat"], bool):
        raise WorldError(f"{where}.repeat: expected true or false, got {shown(data['repeat'])}")
    separation = _distance(f"{where}.min_separation", data.get("min_separation", 0.0))
    axis_separation = _distance(f"{where}.min_axis_separation", data.get("min_axis_separation", 0.0))
    grid = _positive(f"{where}.grid", data["grid"]) if "grid" in data else 0.0
    points: tuple[Point, ...] = ()
    if "points" in data:
        raw = data["points"]
        if not isinstance(raw, Sequence) or isinstance(raw, str) or not raw:
            raise WorldError(f"{where}.points: expected a non-empty list of [x, y] points, got {shown(raw)}")
        points = tuple(_point(f"{where}.points[{i}]", p) for i, p in enumerate(raw))
        if len(points) < 2 and not data.get("repeat", False):
            raise WorldError(f"{where}.points: one point cannot change from goal to goal; set repeat: true")
    first = _point(f"{where}.first", data["first"]) if "first" in data else None
    keep_out = _keep_out(f"{where}.keep_out", data.get("keep_out", []))
    return GoalRule(separation, points, bool(data.get("repeat", False)), grid, keep_out, axis_separation, first)


def _distance(where: str, value: Any) -> float:
    distance = _number(where, value)
    if distance < 0:
        raise WorldError(f"{where}: expected a distance >= 0 m, got {distance:g}")
    return distance


def _keep_out(where: str, data: Any) -> tuple[KeepOut, ...]:
    """``keep_out``: a list of ``{center: [x, y], half: m}`` squares."""
    if not isinstance(data, Sequence) or isinstance(data, str):
        raise WorldError(f"{where}: expected a list of {{center: [x, y], half: m}} squares, got {shown(data)}")
    squares = []
    for i, square in enumerate(data):
        if not isinstance(square, Mapping):
            raise WorldError(f"{where}[{i}]: expected a mapping with center and half, got {shown(square)}")
        _check_keys(f"{where}[{i}]", square, {"center", "half"}, {"center", "half"})
        center = _point(f"{where}[{i}].center", square["center"])
        squares.append(KeepOut(center, _positive(f"{where}[{i}].half", square["half"])))
    return tuple(squares)


def describe_obstacle(obstacle: Obstacle) -> str:
    """A short name for error messages and reports: its shape and where it is."""
    if isinstance(obstacle, Circle | Box):
        return f"{obstacle.kind} at ({obstacle.center[0]:g}, {obstacle.center[1]:g})"
    if isinstance(obstacle, Segment):
        return f"segment from ({obstacle.start[0]:g}, {obstacle.start[1]:g})"
    return f"polygon starting at ({obstacle.points[0][0]:g}, {obstacle.points[0][1]:g})"


def parse_world(data: Mapping[str, Any], source: str = "world") -> World:
    """Build and validate a :class:`World` from a YAML mapping (``source`` names it in errors)."""
    if not isinstance(data, Mapping):
        raise WorldError(f"{source}: expected a mapping at the top level, got {type(data).__name__}")
    _check_keys(source, data, _TOP_KEYS, _TOP_KEYS - _OPTIONAL_TOP_KEYS)
    name = data["name"]
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise WorldError(f"{source}: name: expected {_NAME_TEXT}, got {shown(name)}")
    where = f"world '{name}'"
    arena = _bounds(f"{where}: arena", data["arena"])
    side = max(arena.x[1] - arena.x[0], arena.y[1] - arena.y[0], *map(abs, (*arena.x, *arena.y)))
    if side > MAX_ARENA_SIDE:
        raise WorldError(f"{where}: arena {arena} is larger than {MAX_ARENA_SIDE:g} m (sides and coordinates)")
    goal_region = _bounds(f"{where}: goal_region", data["goal_region"])
    start_data = data["start"]
    if not isinstance(start_data, Mapping):
        raise WorldError(f"{where}: start: expected a mapping with keys x, y, yaw_deg")
    _check_keys(f"{where}: start", start_data, {"x", "y", "yaw_deg"}, {"x", "y"})
    start = Pose(
        _number(f"{where}: start.x", start_data["x"]),
        _number(f"{where}: start.y", start_data["y"]),
        math.radians(_number(f"{where}: start.yaw_deg", start_data.get("yaw_deg", 0.0))),
    )
    goals_data = data["test_goals"]
    if not isinstance(goals_data, Sequence) or isinstance(goals_data, str) or not goals_data:
        raise WorldError(f"{where}: test_goals: expected a non-empty list of [x, y] points")
    test_goals = tuple(_point(f"{where}: test_goals[{i}]", g) for i, g in enumerate(goals_data))
    obstacles_data = data["obstacles"]
    if not isinstance(obstacles_data, Sequence) or isinstance(obstacles_data, str):
        raise WorldError(f"{where}: obstacles: expected a list")
    if len(obstacles_data) > MAX_OBSTACLES:
        raise WorldError(f"{where}: obstacles: {len(obstacles_data)} is more than {MAX_OBSTACLES}")
    obstacles = tuple(_obstacle(f"{where}: obstacles[{i}]", o) for i, o in enumerate(obstacles_data))
    paper_episodes = data.get("paper_episodes")
    if paper_episodes is not None and (not isinstance(paper_episodes, int) or paper_episodes < 1):
        raise WorldError(f"{where}: paper_episodes: expected a positive integer, got {shown(paper_episodes)}")
    description = str(data.get("description", ""))
    motion_start = _motion_start(f"{where}: motion_start_s", data.get("motion_start_s", 0.0))
    goals = _goal_rule(f"{where}: goals", data.get("goals", {}))
    world = World(
        name, arena, start, goal_region, test_goals, obstacles, description, paper_episodes, motion_start, goals
    )
    _validate_geometry(world, where)
    return world


def _validate_geometry(world: World, where: str) -> None:
    """Reject obstacles outside the arena and poses that are inside or touching obstacles."""
    # loads torch: here, not at `import tb3rl`, which a program's numerics (tb3rl.numerics) must precede
    from tb3rl.sim.geometry import WorldGeometry

    for i, obstacle in enumerate(world.obstacles):
        for vertex in obstacle.vertices():
            if not world.arena.contains(vertex):
                state = "moves out of" if moves(obstacle) else "lies outside"
                named = f"obstacles[{i}] ({describe_obstacle(obstacle)})"
                raise WorldError(f"{where}: {named} {state} the arena {world.arena}")
    if not (
        world.arena.contains((world.goal_region.x[0], world.goal_region.y[0]))
        and world.arena.contains((world.goal_region.x[1], world.goal_region.y[1]))
    ):
        raise WorldError(f"{where}: goal_region {world.goal_region} is not inside the arena {world.arena}")
    geometry = WorldGeometry.from_world(world)
    named = [("start pose", (world.start.x, world.start.y))]
    named += [(f"test_goals[{i}]", goal) for i, goal in enumerate(world.test_goals)]
    named += world.goals.named_points()
    for label, point in named:
        if not world.arena.contains(point):
            raise WorldError(f"{where}: {label} {list(point)} is outside the arena {world.arena}")
        clearance = float(geometry.clearance_of(point))
        if clearance < robot.BODY_RADIUS:
            state = "inside an obstacle" if clearance < 0 else f"{clearance:.3f} m from an obstacle"
            raise WorldError(
                f"{where}: {label} {list(point)} is {state}; it needs at least the robot radius "
                f"{robot.BODY_RADIUS} m of clearance"
            )
    _check_start_clear_of_moving(world, where)
    _check_reachable(world, geometry, where)


MAX_PATH_SAMPLES = 200_000  # points of a path the start pose is checked against


def _check_start_clear_of_moving(world: World, where: str, spacing_m: float = 0.005) -> None:
    """The start pose clear of every moving obstacle at every time an episode may start at (sampled every
    ``spacing_m`` of the cylinder's travel): else an episode could begin in a collision."""
    if not world.moving:
        return
    import torch

    from tb3rl.sim.motion import ObstacleMotion

    motion = ObstacleMotion.from_world(world)
    low, high = world.motion_start
    start = torch.tensor([world.start.x, world.start.y], dtype=torch.float64)
    for m, path in enumerate(motion.paths):  # a path repeats: one period of the range is all of it
        span = min(high - low, path.period)
        count = min(max(2, math.ceil(span * path.speed / spacing_m) + 1), MAX_PATH_SAMPLES)
        times = torch.linspace(low, low + span, count, dtype=torch.float64)
        gaps = motion.gaps(start.expand(count, 2), times)[:, m]
        closest, index = gaps.min(0)
        if closest < robot.BODY_RADIUS:
            circle = world.moving[m]
            named = f"obstacles[{world.obstacles.index(circle)}] ({describe_obstacle(circle)})"
            raise WorldError(
                f"{where}: {named} comes within {max(float(closest), 0):.3f} m of the start pose at obstacle "
                f"time {float(times[index]):g} s (in the motion_start_s range); it needs at least the robot "
                f"radius {robot.BODY_RADIUS} m"
            )


REACH_GRID_CELLS = 256  # cells a side of the grid the start's free region is flooded on


def _check_reachable(world: World, geometry: Any, where: str) -> None:
    """Every test goal in the free region the start pose lies in: a walled-off goal fails every trial.

    Flooded on a grid of the arena; a cell is free if its centre has the robot's clearance less half
    a cell diagonal, so the grid's coarseness can only let a goal through, never wall one off.
    """
    import torch
    from scipy import ndimage  # connected regions of a boolean grid; nothing in torch does it

    (x0, x1), (y0, y1) = world.arena.x, world.arena.y
    cell = max(x1 - x0, y1 - y0) / REACH_GRID_CELLS
    xs = torch.arange(x0 + cell / 2, x1, cell, dtype=torch.float64)
    ys = torch.arange(y0 + cell / 2, y1, cell, dtype=torch.float64)
    centres = torch.stack(torch.meshgrid(xs, ys, indexing="ij"), -1).to(geometry.segments.dtype)
    free = (geometry.clearance(centres) >= robot.BODY_RADIUS - cell * 0.71).numpy()
    regions, _ = ndimage.label(free)

    def region_of(point: Point) -> int:
        i = min(int((point[0] - x0) / cell), len(xs) - 1)
        j = min(int((point[1] - y0) / cell), len(ys) - 1)
        return int(regions[i, j])

    start = region_of((world.start.x, world.start.y))
    named = [(f"test_goals[{i}]", goal) for i, goal in enumerate(world.test_goals)]
    for label, goal in named + world.goals.named_points():
        if region_of(goal) != start:
            raise WorldError(
                f"{where}: {label} {list(goal)} cannot be reached from the start pose: obstacles wall it off"
            )


# the paper's order of the built-in worlds, for tables and figures (both layouts of the third last)
WORLD_ORDER = ("first", "second", "third", "third_lab4m")


def world_rank(name: str) -> int:
    """Where a world's rows go in a table: the paper's order, any other world after it."""
    return WORLD_ORDER.index(name) if name in WORLD_ORDER else len(WORLD_ORDER)


def load_world(name_or_path: str | Path) -> World:
    """Load a built-in world by name (``first``, ``second``, ``third``) or any YAML file."""
    path = Path(name_or_path)
    if path.suffix not in {".yaml", ".yml"}:
        path = WORLD_DIR / f"{name_or_path}.yaml"
        if not path.is_file() or name_or_path == FILE_OPTION:
            known = sorted(p.stem for p in WORLD_DIR.glob("*.yaml") if p.stem != FILE_OPTION)
            raise WorldError(f"unknown world '{name_or_path}' (expected one of {known} or a path to a .yaml file)")
    if not os.path.lexists(path):
        raise WorldError(f"world file '{path}' does not exist")
    data = _read_world_yaml(path)
    if path.parent == WORLD_DIR and isinstance(data, Mapping) and set(data) == {"defaults"}:
        return load_world(_alias_target(data["defaults"], path))
    return parse_world(data, source=str(path))


def _alias_target(defaults: Any, path: Path) -> str:
    """The built-in world a built-in alias file names (``defaults: [first]``, as Hydra composes it)."""
    names = {p.stem for p in WORLD_DIR.glob("*.yaml") if p.stem != FILE_OPTION}
    if not (isinstance(defaults, list) and len(defaults) == 1 and defaults[0] in names and defaults[0] != path.stem):
        raise WorldError(f"world file '{path}': defaults: expected one other built-in world's name")
    target = WORLD_DIR / f"{defaults[0]}.yaml"
    if set(_read_world_yaml(target)) == {"defaults"}:
        raise WorldError(f"world file '{path}': an alias of an alias ('{defaults[0]}')")
    return defaults[0]


def check_world_file(path: Path) -> None:
    """Size, encoding and aliases of a world file, before Hydra's loader (which expands aliases) reads it."""
    _read_world_yaml(path)


def _read_world_yaml(path: Path) -> Any:
    """A world file's YAML: a regular file (no link, no fifo) of at most MAX_WORLD_FILE_BYTES, parsed
    within tb3rl.files.parse_yaml's bounds."""
    try:
        text = read_regular_text(path, MAX_WORLD_FILE_BYTES)
    except UserInputError as error:
        raise WorldError(f"world file {error}") from None
    return parse_yaml(text, f"world file '{path}'", WorldError)


def world_from_config(config: Mapping[str, Any] | str | Path | World, source: str | None = None) -> World:
    """Accept whatever a caller holds: a World, a name, a path or a (Hydra) mapping; a mapping of
    ``path`` alone is a world file (``conf/world/file.yaml``, selected by ``world=<path>.yaml``)."""
    if isinstance(config, World):
        return config
    if isinstance(config, str | Path):
        return load_world(config)
    from omegaconf import DictConfig, OmegaConf

    if isinstance(config, DictConfig):
        config = OmegaConf.to_container(config, resolve=True)
    if isinstance(config, Mapping) and set(config) == {"path"}:
        return load_world(config["path"])
    return parse_world(config) if source is None else parse_world(config, source=source)
