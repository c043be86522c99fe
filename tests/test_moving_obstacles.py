"""Moving cylinders: their paths, both backends seeing and touching them where they are, the stages' files."""

from __future__ import annotations

import copy
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from tb3rl import robot
from tb3rl.envs.config import EnvConfig
from tb3rl.envs.task import NavTask, make_simulator
from tb3rl.errors import ConfigError
from tb3rl.sim.motion import ObstacleMotion
from tb3rl.sim.torch_sim import TorchSimulator
from tb3rl.training.job import train_job
from tb3rl.worlds import WorldError, load_world, parse_world

from .helpers import TINY_RUN, compose_run, killed_after_a_cut, same_run

BACKENDS = ("torch", "pymunk")
MOVING_WORLDS = ["robotis_stage3", "robotis_stage4", "robotis_stage3_ros1"]


def world_with(*obstacles: dict[str, Any], **top: Any) -> dict[str, Any]:
    """A 6 m arena, the robot at the origin facing +x, and ``obstacles``."""
    return {
        "name": "moving",
        "arena": {"x": [-3.0, 3.0], "y": [-3.0, 3.0]},
        "start": {"x": 0.0, "y": 0.0},
        "goal_region": {"x": [-2.5, 2.5], "y": [-2.5, 2.5]},
        "test_goals": [[2.5, 2.5]],
        "obstacles": list(obstacles),
        **top,
    }


def mover(center: list[float], radius: float = 0.1, kind: str = "waypoints", **motion: Any) -> dict[str, Any]:
    return {"kind": "circle", "center": center, "radius": radius, "motion": {"kind": kind, **motion}}


def simulators(world, count: int = 1) -> dict[str, Any]:
    return {
        b: make_simulator(world, count, EnvConfig(sim=b, sim_dtype="float64"), torch.device("cpu")) for b in BACKENDS
    }


def test_a_rotating_cylinder_is_where_the_turn_puts_it() -> None:
    motion = ObstacleMotion.from_world(load_world("robotis_stage3"))  # once in 80 s about the centre
    centers = motion.centers(torch.tensor([0.0, 20.0, 40.0, 80.0]))  # [T, 4, 2]
    first = centers[:, 0]  # starts at (1, 1): a quarter turn counter-clockwise is (-1, 1)
    expected = torch.tensor([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, 1.0]], dtype=torch.float64)
    assert torch.allclose(first, expected, atol=1e-12)


def test_a_waypoint_loop_turns_its_corners_inside_a_step() -> None:
    """(0, 0) -> (1, 0) -> (1, 1) -> back at 0.5 m/s: legs of 1, 1 and sqrt 2 m."""
    world = parse_world(world_with(mover([0.0, -2.0], points=[[1.0, -2.0], [1.0, -1.0]], speed=0.5)))
    motion = ObstacleMotion.from_world(world)
    loop = (2 + math.sqrt(2)) / 0.5
    times = torch.tensor([1.0, 2.2, 3.0, 4.0 + math.sqrt(2) / 0.5 / 2, loop + 0.4])
    expected = [[0.5, -2.0], [1.0, -1.9], [1.0, -1.5], [0.5, -1.5], [0.2, -2.0]]
    assert torch.allclose(motion.centers(times)[:, 0], torch.tensor(expected, dtype=torch.float64), atol=1e-12)
    # a control step that turns the first corner: its sub-step times straddle it, each placed on its leg
    sub = ObstacleMotion.step_times(torch.tensor([1.9], dtype=torch.float64), 10, 0.02)[:, 0]
    centers = motion.centers(sub)[:, 0]
    assert torch.allclose(centers[4], torch.tensor([1.0, -2.0], dtype=torch.float64), atol=1e-12)  # at t = 2.0
    assert torch.allclose(centers[-1], torch.tensor([1.0, -1.95], dtype=torch.float64), atol=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_lidar_sees_a_moving_cylinder_where_it_is_at_the_scan(backend: str) -> None:
    """A cylinder closing in along the robot's heading at 0.5 m/s: the front beam's range at two times."""
    world = parse_world(world_with(mover([1.5, 0.0], points=[[0.5, 0.0]], speed=0.5)))
    sim = simulators(world)[backend]
    sim.reset(torch.tensor([0]), torch.zeros(1, 3, dtype=torch.float64))
    front = 0  # the first beam looks along the heading
    origin = robot.LIDAR_MOUNT_OFFSET
    assert sim.scan()[0, front].item() == pytest.approx(1.5 - 0.1 - origin, abs=1e-9)
    stopped = torch.zeros(1, dtype=torch.float64)
    for _ in range(5):  # 1 s
        assert not sim.step(stopped, stopped).any()
    assert sim.scan()[0, front].item() == pytest.approx(1.0 - 0.1 - origin, abs=1e-9)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_cylinder_running_into_a_standing_robot_is_a_collision(backend: str) -> None:
    """Contact when the centres come within 0.105 + 0.1 m: at t = (1 - 0.205) / 0.5 = 1.59 s, in step 8."""
    world = parse_world(world_with(mover([1.0, 0.0], points=[[-1.0, 0.0]], speed=0.5)))
    sim = simulators(world)[backend]
    sim.reset(torch.tensor([0]), torch.zeros(1, 3, dtype=torch.float64))
    stopped = torch.zeros(1, dtype=torch.float64)
    contacts = [bool(sim.step(stopped, stopped)[0]) for _ in range(9)]
    assert contacts.index(True) == 7  # the step from 1.4 s to 1.6 s


def test_a_task_ends_the_episode_of_a_robot_a_cylinder_runs_into() -> None:
    world = parse_world(world_with(mover([0.25, 0.6], points=[[0.25, -0.6]], speed=0.5)))
    task = NavTask(world, EnvConfig(lidar_noise_std=0.0), 1, seed=0, fixed_goals=torch.tensor([[2.5, 0.0]]))
    task.reset()
    collided = [bool(task.step(torch.tensor([2])).collision[0]) for _ in range(8)]  # straight on at 0.15 m/s
    assert any(collided)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_reset_restores_the_start_phase(backend: str) -> None:
    world = load_world("robotis_stage4")  # motion_start_s is a range: fix the clock at 0 by hand
    sim = simulators(world, 2)[backend]
    start = torch.zeros(2, 3, dtype=torch.float64)
    sim.reset(torch.arange(2), start)
    fresh = sim.scan().clone()
    turn = torch.tensor([0.75, -0.75], dtype=torch.float64)
    for _ in range(30):
        sim.step(torch.full((2,), 0.0, dtype=torch.float64), turn)
    sim.reset(torch.arange(2), start)
    assert torch.equal(sim.scan(), fresh)


def test_the_same_seed_gives_the_same_phases_and_another_seed_others() -> None:
    world = load_world("robotis_stage3")

    def episode_starts(seed: int) -> torch.Tensor:
        task = NavTask(world, EnvConfig(), 4, seed=seed)
        task.reset()
        clocks = [task.sim._clock.clone()]
        task.reset()
        return torch.stack([*clocks, task.sim._clock.clone()])

    first = episode_starts(3)
    assert torch.equal(first, episode_starts(3))
    assert not torch.equal(first, episode_starts(4))
    assert ((first >= 0) & (first < 80)).all() and not torch.equal(first[0], first[1])


@pytest.mark.parametrize(
    "name",
    # slow: ROS 1's stage 3 turns as ROS 2's does, about another centre (the default suite has both motions)
    ["robotis_stage3", "robotis_stage4", pytest.param("robotis_stage3_ros1", marks=pytest.mark.slow)],
)
def test_backends_agree_along_episodes_with_moving_cylinders(name: str) -> None:
    """Full episodes under shared random actions, noise off: the same terminations, collisions, goals,
    rewards and (before contact) poses and scans; some of the collisions are with a moving cylinder."""
    world = load_world(name)
    num_envs, steps = 24, 400
    config = {"lidar_noise_std": 0.0, "sim_dtype": "float64"}
    tasks = {b: NavTask(world, EnvConfig(sim=b, **config), num_envs, seed=5) for b in BACKENDS}
    generator = torch.Generator().manual_seed(11)
    weights = torch.tensor([0.1, 0.15, 0.5, 0.15, 0.1])
    actions = torch.multinomial(weights, steps * num_envs, True, generator=generator).reshape(steps, num_envs)
    for task in tasks.values():
        task.reset()
    motion = ObstacleMotion.from_world(world)
    alive, moving_hits = torch.ones(num_envs, dtype=torch.bool), 0
    for t in range(steps):
        clocks = tasks["torch"].sim._clock.clone()
        a, b = (task.step(actions[t]) for task in tasks.values())
        for key in ("terminated", "collision", "success", "reward"):
            assert torch.equal(getattr(a, key)[alive], getattr(b, key)[alive]), f"step {t}: {key}"
        free = alive & ~a.collision
        if free.any():
            assert (a.pose[free, :2] - b.pose[free, :2]).abs().max().item() < 1e-4
            assert (a.observation[free] - b.observation[free]).abs().max().item() < 1e-4
        hit = alive & a.collision
        if hit.any():
            gaps = motion.gaps(a.pose[hit, :2].double(), clocks[hit] + 0.2).amin(-1)
            moving_hits += int((gaps < 0.3).sum())
        alive &= ~a.terminated
    assert moving_hits >= 1


@pytest.mark.parametrize("name", MOVING_WORLDS)
def test_checking_every_robot_for_contact_equals_culling_with_moving_cylinders(name: str) -> None:
    world = load_world(name)
    count = 256
    generator = torch.Generator().manual_seed(8)
    angle = torch.rand(count, generator=generator) * 2 * math.pi
    start = torch.stack((0.4 * torch.cos(angle), 0.4 * torch.sin(angle), angle), -1)
    clocks = torch.rand(count, generator=generator, dtype=torch.float64) * 100
    turns = torch.tensor([-1.5, -0.75, 0.0, 0.75, 1.5])[torch.randint(0, 5, (60, count), generator=generator)]
    runs = {}
    for cull in (True, False):
        sim = TorchSimulator(world, count)
        sim.cull_contacts = cull
        sim.reset(torch.arange(count), start, clocks)
        contacts, poses = [], []
        for turn in turns:
            contacts.append(sim.step(torch.full((count,), 0.22), turn))
            poses.append(sim.poses())
        runs[cull] = (torch.stack(contacts), torch.stack(poses))
    assert runs[True][0].any(0).float().mean() > 0.3
    assert torch.equal(runs[True][0], runs[False][0])
    assert torch.equal(runs[True][1], runs[False][1])


@pytest.mark.parametrize("name", ["robotis_stage1", "robotis_stage2", *MOVING_WORLDS, "robotis_stage4_ros1"])
def test_the_stages_run_the_papers_task(name: str) -> None:
    """26 observations and 5 actions in every stage, and a hundred steps of random driving."""
    task = NavTask(load_world(name), EnvConfig(), 8, seed=1)
    result = task.reset()
    assert result.observation.shape == (8, 26) and task.num_actions == 5
    for _ in range(100):
        result = task.step(torch.randint(0, 5, (8,)))
        task.reset(result.terminated | result.truncated)


def test_the_ros1_stages_1_and_2_are_the_papers_worlds() -> None:
    assert load_world("robotis_stage1_ros1") == load_world("first")
    assert load_world("robotis_stage2_ros1") == load_world("second")


BASE = world_with(mover([1.0, 1.0], about=[0.0, 0.0], rate=0.5, kind="rotate"))


def variant(path: str, value: Any) -> dict[str, Any]:
    """BASE with the moving obstacle's ``path`` (dotted inside it) set to ``value``."""
    data = copy.deepcopy(BASE)
    node = data["obstacles"][0]
    *parents, leaf = path.split(".")
    for part in parents:
        node = node[part]
    node[leaf] = value
    return data


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (variant("center", [2.5, 2.5]), r"obstacles\[0\] \(circle at \(2.5, 2.5\)\) moves out of the arena"),
        (
            world_with(mover([1.0, 0.0], points=[[3.5, 0.0]], speed=0.1)),
            r"obstacles\[0\] \(circle at \(1, 0\)\) moves out of the arena",
        ),
        (
            world_with(mover([1.0, 0.0], points=[[2.0, 0.0]], speed=-0.1)),
            r"obstacles\[0\].motion.speed: expected a positive speed in m/s, got -0.1",
        ),
        (world_with(mover([1.0, 0.0], points=[], speed=0.1)), r"motion.points: expected a non-empty list"),
        (world_with(mover([1.0, 0.0], points=[[1.0, 0.0]], speed=0.1)), r"the path has no length"),
        (variant("motion.rate", 0), r"motion.rate: expected a non-zero turning rate"),
        (variant("motion.kind", "orbit"), r"unknown motion kind 'orbit' \(expected one of \['rotate', 'waypoints'\]\)"),
        (variant("motion.period", 3), r"motion: unknown key 'period'"),
        (
            world_with({"kind": "box", "center": [1.0, 1.0], "size": [0.2, 0.2], "motion": {"kind": "rotate"}}),
            r"obstacles\[0\].motion: only circles move, not a box",
        ),
        (
            world_with(mover([1.0, 0.0], points=[[-1.0, 0.0]], speed=0.1), motion_start_s=[0.0, 20.0]),
            r"obstacles\[0\] \(circle at \(1, 0\)\) comes within 0.000 m of the start pose at obstacle time 10 s",
        ),
        ({**BASE, "motion_start_s": -1}, r"motion_start_s: expected times from 0 to 1e\+06 s, got -1"),
        ({**BASE, "motion_start_s": [0, 1e300]}, r"motion_start_s: expected times from 0 to 1e\+06 s"),
        (
            world_with(mover([1.0, 0.0], points=[[2.0, 0.0]], speed=1e-300)),
            r"motion.speed: a cylinder speed of 1e-300 m/s, expected 0.0001 to 5 m/s",
        ),
        (variant("motion.rate", 1e9), r"motion.rate \(times the orbit's 1.41421 m\): a cylinder speed of 1.41421e\+09"),
        (variant("motion.about", [1.0, 1.0]), r"motion.about: the centre itself"),
        ({**BASE, "motion_start_s": [5, 1]}, r"motion_start_s: expected \[low, high\] with low < high"),
    ],
)
def test_bad_motions_are_refused_in_one_line(data: dict[str, Any], message: str) -> None:
    with pytest.raises(WorldError, match=message) as error:
        parse_world(data)
    assert "\n" not in str(error.value)


@pytest.mark.parametrize("backend", ["torch", pytest.param("pymunk", marks=pytest.mark.slow)])
def test_a_run_in_a_moving_world_killed_mid_episode_resumes_exactly(
    backend: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Stage 4 (random phases, waypoint loops), four robots: killed right after a checkpoint that cuts
    episodes (their obstacle clocks mid-way) and resumed, the run's numbers are the uninterrupted run's."""
    args = [*TINY_RUN, "world=robotis_stage4", f"env.sim={backend}", "train.num_envs=4", "train.frames=600"]
    args += ["env.max_steps=40"]
    train_job(compose_run(args, run_dir=tmp_path / "whole"))
    with killed_after_a_cut(monkeypatch):
        train_job(compose_run(args, run_dir=tmp_path / "killed"))
    clock = torch.load(tmp_path / "killed" / "checkpoint.pt", weights_only=True)["task"]["sim"]["clock"]
    assert (clock > 0).all()
    train_job(compose_run([*args, "resume=true"], run_dir=tmp_path / "killed"))
    same_run(tmp_path / "whole", tmp_path / "killed")


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(
    "clock", [torch.zeros(3, dtype=torch.float64), torch.tensor([1.0, math.nan]), torch.tensor([-1.0, 0.0])]
)
def test_a_saved_clock_that_does_not_fit_is_refused(backend: str, clock: torch.Tensor) -> None:
    sim = simulators(load_world("robotis_stage3"), 2)[backend]
    state = sim.state_dict()
    with pytest.raises(ValueError, match="sim clock: expected"):
        sim.load_state_dict({**state, "clock": clock})


def goal_sequence(world, episodes: int, robots: int = 3, seeds: int | list[int] = 2) -> torch.Tensor:
    """[episodes, robots, 2]: each robot's goals over ``episodes`` resets (two blocks of robots by default)."""
    task = NavTask(world, EnvConfig(), robots * (len(seeds) if isinstance(seeds, list) else 1), seed=seeds)
    return torch.stack([task.reset().goal.clone() for _ in range(episodes)])


def test_goals_from_a_list_never_repeat_unless_asked() -> None:
    listed = [[1.5, 1.5], [-1.5, 1.5], [1.5, -1.5]]
    goals = goal_sequence(parse_world(world_with(goals={"points": listed})), 40, seeds=[1, 2])
    points = torch.tensor(listed)
    assert (goals[..., None, :] == points).all(-1).any(-1).all()  # every goal one of the list
    assert not (goals[1:] == goals[:-1]).all(-1).any()  # never the previous one
    repeated = goal_sequence(parse_world(world_with(goals={"points": listed, "repeat": True})), 40, seeds=[1, 2])
    assert (repeated[1:] == repeated[:-1]).all(-1).any()


def test_goals_drawn_in_the_region_keep_away_from_the_previous_one() -> None:
    goals = goal_sequence(parse_world(world_with(goals={"min_separation": 1.5})), 60, seeds=[3, 4])
    steps = torch.linalg.vector_norm(goals[1:] - goals[:-1], dim=-1)
    assert (steps >= 1.5).all()
    free = goal_sequence(parse_world(world_with()), 60, seeds=[3, 4])
    assert (torch.linalg.vector_norm(free[1:] - free[:-1], dim=-1) < 1.5).any()


def test_robotis_ros1_stage3_goals_follow_respawn_goal_py() -> None:
    """ROBOTIS's ROS 1 rule: the first goal (0.6, 0), then the 0.1 m grid of [-1.2, 1.2]^2 without the
    0.4 m squares about the cylinders' places and the start, never within 1 m of the last goal on both axes."""
    world = load_world("robotis_stage3_ros1")
    goals = goal_sequence(world, 80, robots=3, seeds=[5, 6])  # [episodes, robots, 2]
    assert (goals[0] == torch.tensor([0.6, 0.0])).all()
    drawn = goals[1:]
    tenths = drawn * 10
    assert torch.allclose(tenths, tenths.round(), atol=1e-4) and (drawn.abs() <= 1.2 + 1e-6).all()
    for cx, cy in [(0.6, 0.6), (0.6, -0.6), (-0.6, 0.6), (-0.6, -0.6), (0.0, 0.0)]:
        inside = ((drawn[..., 0] - cx).abs() <= 0.4 + 1e-6) & ((drawn[..., 1] - cy).abs() <= 0.4 + 1e-6)
        assert not inside.any(), (cx, cy)
    step = (goals[1:] - goals[:-1]).abs()
    assert not (step < 1.0 - 1e-6).all(-1).any()  # the last goal's 1 m, on both axes at once
    assert (step < 1.0).any(-1).any()  # one axis alone may be near (a Chebyshev rule, not a distance)
    assert len({tuple(g) for g in (tenths.round().int().reshape(-1, 2)).tolist()}) > 40  # the grid, not a few points
    again = goal_sequence(world, 80, robots=3, seeds=[5, 6])
    assert torch.equal(goals, again)


def test_a_goal_rule_that_leaves_no_goal_is_one_line() -> None:
    world = parse_world(world_with(goals={"keep_out": [{"center": [0.0, 0.0], "half": 5.0}]}))
    with pytest.raises(ConfigError, match=r"could not sample goals .* or loosen the world's goals rule") as error:
        goal_sequence(world, 1)
    assert "\n" not in str(error.value)


def test_a_block_s_goals_do_not_depend_on_its_mates() -> None:
    world = load_world("robotis_stage4_ros1")
    together = goal_sequence(world, 20, robots=2, seeds=[7, 8])
    alone = goal_sequence(world, 20, robots=2, seeds=[8])
    assert torch.equal(together[:, 2:], alone)


@pytest.mark.parametrize(
    ("goals", "message"),
    [
        (
            {"points": [[1.0, 1.0]], "min_separation": 1.0},
            r"goals: min_separation applies to goals drawn in the region",
        ),
        ({"points": [[1.0, 1.0]]}, r"goals.points: one point cannot change from goal to goal; set repeat: true"),
        ({"points": []}, r"goals.points: expected a non-empty list"),
        ({"points": [[1.0, 1.0], [0.05, 0.0]], "repeat": "yes"}, r"goals.repeat: expected true or false, got 'yes'"),
        ({"min_separation": -1}, r"goals.min_separation: expected a distance >= 0 m, got -1"),
        ({"points": [[1.0, 1.0], [-1.0, 2.0]]}, r"goals.points\[1\] \[-1.0, 2.0\] is inside an obstacle"),
        ({"spacing": 1}, r"goals: unknown key 'spacing'"),
        ({"points": [[1.0, 1.0], [1.5, 1.5]], "grid": 0.1}, r"goals: grid applies to goals drawn in the region"),
        ({"grid": 0}, r"goals.grid: expected a positive size, got 0"),
        ({"min_axis_separation": -0.5}, r"goals.min_axis_separation: expected a distance >= 0 m, got -0.5"),
        ({"keep_out": [{"center": [0.0, 0.0]}]}, r"goals.keep_out\[0\]: missing key 'half'"),
        ({"keep_out": {"center": [0, 0], "half": 1}}, r"goals.keep_out: expected a list of \{center"),
        ({"first": [9.0, 0.0]}, r"goals.first \[9.0, 0.0\] is outside the arena"),
    ],
)
def test_bad_goal_rules_are_refused_in_one_line(goals: dict[str, Any], message: str) -> None:
    data = world_with({"kind": "box", "center": [-1.0, 2.0], "size": [0.5, 0.5]}, goals=goals)
    with pytest.raises(WorldError, match=message) as error:
        parse_world(data)
    assert "\n" not in str(error.value)


def test_pictures_draw_moving_cylinders_where_they_are_or_their_paths(tmp_path: Path) -> None:
    from tb3rl.envs.render import plot_trajectories, render_frame

    world = load_world("robotis_stage3")
    frames = [render_frame(world, (0.0, 0.0, 0.0), (1.8, 1.8), obstacle_time=t, size_px=200) for t in (0.0, 10.0, 0.0)]
    assert not np.array_equal(frames[0], frames[1]) and np.array_equal(frames[0], frames[2])
    assert plot_trajectories(world, [np.zeros((3, 2))], tmp_path / "paths.png").stat().st_size > 0


def test_failures_near_a_cylinder_s_path_are_named_after_the_moving_cylinder() -> None:
    from tb3rl.analysis.failures import ObstacleLocator

    world = parse_world(
        world_with(
            {"kind": "box", "center": [2.0, -2.0], "size": [0.4, 0.4]},
            mover([1.0, 0.0], kind="rotate", about=[0.0, 0.0], rate=0.5),
        )
    )
    locator = ObstacleLocator(world)
    name, gap = locator.nearest(0.0, -1.2)  # on the orbit's far side: the cylinder passes there
    assert name == "#2 circle at (1, 0), moving" and gap == pytest.approx(0.1, abs=1e-3)
    assert locator.nearest(2.0, -2.4)[0] == "#1 box at (2, -2)"
    # with the obstacle clock: where the cylinder is then (a quarter turn, pi s at 0.5 rad/s, puts it at (0, 1))
    name, gap = locator.nearest(0.0, 1.2, clock=math.pi)
    assert name == "#2 circle at (1, 0), moving" and gap == pytest.approx(0.2 - 0.1, abs=1e-6)
    assert locator.nearest(0.0, -1.2, clock=math.pi)[0] == "#1 box at (2, -2)"  # the cylinder is far from it then


def test_a_recorded_trial_keeps_its_obstacle_clock_for_the_gif(tmp_path: Path) -> None:
    from PIL import Image

    from tb3rl.envs.nav_env import NavEnv
    from tb3rl.envs.render import save_trial_gif
    from tb3rl.training.evaluate import play_trials, summarise_protocol

    world = load_world("robotis_stage3")
    env = NavEnv(world, EnvConfig(), num_envs=2, seed=0, fixed_goals=torch.tensor([[1.8, 1.8], [1.8, 1.8]]))

    def straight_on(td):
        return td.set("action", torch.full((2,), 2))

    played = play_trials(env, straight_on, 5, record=True)
    clocks = played.clocks  # [trials, T + 1]: each trial's own start phase, then 0.2 s a step
    assert clocks.shape == (2, 6) and not torch.equal(clocks[0], clocks[1])
    summary, _ = summarise_protocol(played, world, 2, 0.0)  # results.json keeps each start clock
    assert [t["obstacle_clock"] for t in summary["trial_outcomes"]] == clocks[:, 0].tolist()
    static, _ = summarise_protocol(played, replace(world, obstacles=world.static_obstacles), 2, 0.0)
    assert "obstacle_clock" not in static["trial_outcomes"][0]  # a static world's results are as they were
    assert torch.allclose(clocks[:, 1:] - clocks[:, :-1], torch.full((2, 5), 0.2, dtype=torch.float64))
    path = tmp_path / "trial.gif"
    save_trial_gif(world, played.poses[0], played.observations[0], (1.8, 1.8), path, 0.2, clocks=clocks[0].tolist())
    assert Image.open(path).n_frames == 6
