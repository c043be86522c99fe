"""The vectorised torch backend against the pymunk reference, noise off."""

from __future__ import annotations

import math
from collections.abc import Callable

import pytest
import torch

import tb3rl
from tb3rl.envs.config import EnvConfig
from tb3rl.envs.task import NavTask, make_simulator
from tb3rl.sim.geometry import WorldGeometry
from tb3rl.sim.torch_sim import TorchSimulator, _running_sum
from tb3rl.worlds import load_world, parse_world

WORLDS = ["first", "second", "third"]


def free_poses(world, count: int, seed: int) -> torch.Tensor:
    geometry = WorldGeometry.from_world(world)
    generator = torch.Generator().manual_seed(seed)
    low = torch.tensor([world.arena.x[0], world.arena.y[0]], dtype=torch.float64)
    span = torch.tensor([world.arena.x[1] - world.arena.x[0], world.arena.y[1] - world.arena.y[0]], dtype=torch.float64)
    points = low + span * torch.rand(count * 4, 2, generator=generator, dtype=torch.float64)
    points = points[geometry.clearance(points) > 0.11][:count]
    yaw = (torch.rand(points.shape[0], 1, generator=generator, dtype=torch.float64) * 2 - 1) * math.pi
    return torch.cat((points, yaw), -1)


@pytest.mark.parametrize("name", WORLDS)
@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_scans_agree_at_random_free_poses(name: str, dtype: str) -> None:
    world = load_world(name)
    poses = free_poses(world, 2000, seed=WORLDS.index(name))
    assert poses.shape[0] == 2000
    scans = {}
    for backend in ("torch", "pymunk"):
        sim = make_simulator(world, poses.shape[0], EnvConfig(sim=backend, sim_dtype=dtype), torch.device("cpu"))
        sim.reset(torch.arange(poses.shape[0]), poses)
        scans[backend] = sim.scan().double()
    torch_scan, pymunk_scan = scans["torch"], scans["pymunk"]
    assert torch.equal(torch.isinf(torch_scan), torch.isinf(pymunk_scan))
    finite = torch.isfinite(pymunk_scan)
    assert (torch_scan[finite] - pymunk_scan[finite]).abs().max().item() < 1e-4


@pytest.mark.parametrize(
    # slow: the first world's walls are the second's, without its cylinders
    "name",
    [pytest.param(w, marks=pytest.mark.slow) if w == "first" else w for w in WORLDS],
)
def test_same_actions_same_episodes(name: str) -> None:
    """Full episodes under shared random actions: poses, collision and goal steps, rewards."""
    world = load_world(name)
    num_envs, steps = 16, 500
    config = {"lidar_noise_std": 0.0, "sim_dtype": "float64"}
    tasks = {b: NavTask(world, EnvConfig(sim=b, **config), num_envs, seed=5) for b in ("torch", "pymunk")}
    generator = torch.Generator().manual_seed(11)
    # biased towards going straight so that some episodes last, reach goals or hit things late
    actions = torch.multinomial(torch.tensor([0.1, 0.15, 0.5, 0.15, 0.1]), steps * num_envs, True, generator=generator)
    actions = actions.reshape(steps, num_envs)
    for task in tasks.values():
        task.reset()
    alive = torch.ones(num_envs, dtype=torch.bool)
    outcomes = 0
    for t in range(steps):
        results = {b: task.step(actions[t]) for b, task in tasks.items()}
        a, b = results["torch"], results["pymunk"]
        assert torch.equal(a.terminated[alive], b.terminated[alive]), f"step {t}"
        assert torch.equal(a.collision[alive], b.collision[alive]), f"step {t}"
        assert torch.equal(a.success[alive], b.success[alive]), f"step {t}"
        assert torch.equal(a.reward[alive], b.reward[alive]), f"step {t}"
        free = alive & ~a.collision  # after contact the backends resolve it differently
        assert (a.pose[free, :2] - b.pose[free, :2]).abs().max().item() < 1e-4 if free.any() else True
        outcomes += int(a.terminated[alive].sum())
        alive &= ~a.terminated
    assert outcomes >= 4


def test_default_float32_backend_tracks_pymunk_over_an_episode() -> None:
    world = load_world("first")
    tasks = {b: tb3rl.make_env(world, num_envs=1, sim=b, lidar_noise_std=0.0).task for b in ("torch", "pymunk")}
    for task in tasks.values():
        task.reset(goals=torch.tensor([[1.5, 1.5]]))
    for t in range(500):
        action = torch.tensor([4 if (t // 20) % 2 else 0])
        a, b = (task.step(action) for task in tasks.values())
        assert (a.pose[0, :2] - b.pose[0, :2]).abs().max().item() < 1e-4
        assert bool(a.truncated[0]) == bool(b.truncated[0])


@pytest.mark.parametrize("name", WORLDS)
def test_broadcast_and_looped_geometry_agree(name: str) -> None:
    world = load_world(name)
    geometry = WorldGeometry.from_world(world)
    poses = free_poses(world, 300, seed=9)
    angles = poses[:, 2:3] + torch.linspace(0, 2 * math.pi, 24, dtype=torch.float64)
    broadcast = geometry._cast_rays_broadcast(poses[:, :2], angles)
    looped = geometry._cast_rays_looped(poses[:, :2], angles)
    assert torch.equal(torch.isinf(broadcast), torch.isinf(looped))
    finite = torch.isfinite(broadcast)
    assert torch.allclose(broadcast[finite], looped[finite], atol=1e-9)
    region = torch.tensor([[world.arena.x[0], world.arena.y[0]]], dtype=torch.float64)
    span = torch.tensor(
        [[world.arena.x[1] - world.arena.x[0], world.arena.y[1] - world.arena.y[0]]], dtype=torch.float64
    )
    points = region + span * torch.rand(5000, 2, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    assert torch.allclose(geometry._clearance_broadcast(points), geometry._clearance_looped(points), atol=1e-9)


@pytest.mark.parametrize("name", WORLDS)
def test_lidar_skips_only_faces_no_ray_from_the_arena_can_hit_first(name: str) -> None:
    world = load_world(name)
    hidden = TorchSimulator(world, 1).ray_geometry.hidden  # None: the walls do not close the arena's bounds
    assert (0 if hidden is None else int(hidden.sum())) == {"first": 12, "second": 12, "third": 0}[name]
    full = WorldGeometry.from_world(world)
    culled = full.hide_back_faces(world.arena.x, world.arena.y)
    generator = torch.Generator().manual_seed(3)
    low = torch.tensor([world.arena.x[0], world.arena.y[0]], dtype=torch.float64)
    span = torch.tensor([world.arena.x[1], world.arena.y[1]], dtype=torch.float64) - low
    points = low + span * torch.rand(20000, 2, generator=generator, dtype=torch.float64)
    points = points[full.clearance(points) > 0][:5000]  # anywhere free, right up to the surfaces
    angles = torch.rand(points.shape[0], 24, generator=generator, dtype=torch.float64) * 2 * math.pi
    for dtype in (torch.float64, torch.float32):
        origins, rays = points.to(dtype), angles.to(dtype)
        for cast in ("_cast_rays_broadcast", "_cast_rays_looped"):
            seen = getattr(culled.to("cpu", dtype), cast)(origins, rays)
            assert torch.equal(seen, getattr(full.to("cpu", dtype), cast)(origins, rays)), (dtype, cast)


def test_lidar_keeps_every_face_when_the_walls_leave_a_gap() -> None:
    walls = [
        {"kind": "box", "center": [0.0, 1.925], "size": [4.0, 0.15]},
        {"kind": "box", "center": [0.0, -1.925], "size": [4.0, 0.15]},
        {"kind": "box", "center": [1.925, 0.0], "size": [0.15, 4.0]},
        {"kind": "box", "center": [-1.925, 1.0], "size": [0.15, 2.0]},  # a 2 m opening below this one
    ]
    data = {
        "name": "open",
        "arena": {"x": [-2.0, 2.0], "y": [-2.0, 2.0]},
        "start": {"x": 0.0, "y": 0.0},
        "goal_region": {"x": [-1.5, 1.5], "y": [-1.5, 1.5]},
        "test_goals": [[1.0, 1.0]],
        "obstacles": walls,
    }
    sim = TorchSimulator(parse_world(data), 1)
    assert sim.ray_geometry is sim.geometry
    data["obstacles"][3] = {"kind": "box", "center": [-1.925, 0.0], "size": [0.15, 4.0]}
    assert int(TorchSimulator(parse_world(data), 1).ray_geometry.hidden.sum()) == 12


@pytest.mark.slow  # compiles (env.sim_compile is a switch, not the default)
def test_written_out_running_sum_equals_cumsum() -> None:
    """The compiled kinematics' sub-step sums are the eager ones, to the bit."""
    values = torch.randn(10, 4096, generator=torch.Generator().manual_seed(0)) * 0.01
    assert torch.equal(torch.compile(_running_sum, dynamic=False)(values), torch.cumsum(values, 0))


@pytest.mark.slow  # compiles (env.sim_compile is a switch, not the default)
def test_compiled_torch_backend_matches_eager() -> None:
    world = load_world("second")
    results = {}
    for compiled in (False, True):
        task = NavTask(world, EnvConfig(sim_compile=compiled, lidar_noise_std=0.0), 64, seed=2)
        task.reset()
        generator = torch.Generator().manual_seed(4)
        trace = []
        for _ in range(40):
            result = task.step(torch.randint(0, 5, (64,), generator=generator))
            trace.append(torch.cat((result.observation, result.pose, result.reward[:, None]), -1))
        results[compiled] = torch.stack(trace)
    assert torch.allclose(results[False], results[True], atol=1e-4)


@pytest.mark.slow  # compiling takes most of a minute
def test_compiled_kinematics_give_the_same_contacts() -> None:
    """Compiled kinematics feed the same near-robot culling and contact search as eager ones."""
    world = load_world("second")
    free = free_poses(world, 256, seed=5)
    runs = {}
    for compiled in (False, True):
        sim = TorchSimulator(world, 256, compile=compiled)
        sim.reset(torch.arange(256), free)
        contacts, poses = [], []
        for _ in range(40):  # full speed ahead: most robots reach a wall or a cylinder
            contacts.append(sim.step(torch.full((256,), 0.22), torch.zeros(256)))
            poses.append(sim.poses())
        runs[compiled] = (torch.stack(contacts), torch.stack(poses))
    assert runs[False][0].any(0).float().mean() > 0.5
    assert torch.equal(runs[False][0], runs[True][0])
    assert torch.allclose(runs[False][1], runs[True][1], atol=1e-5)


@pytest.mark.parametrize("name", WORLDS)
def test_checking_every_robot_for_contact_equals_culling(name: str) -> None:
    """The GPU's path (every robot's sub-steps checked, no host read) gives the CPU's culled contacts
    and poses to the bit, with robots turning into walls and obstacles at full speed."""
    world = load_world(name)
    free = free_poses(world, 512, seed=7)
    generator = torch.Generator().manual_seed(8)
    turns = torch.tensor([-1.5, -0.75, 0.0, 0.75, 1.5])[torch.randint(0, 5, (60, free.shape[0]), generator=generator)]
    runs = {}
    for cull in (True, False):
        sim = TorchSimulator(world, free.shape[0])
        sim.cull_contacts = cull
        sim.reset(torch.arange(free.shape[0]), free)
        contacts, poses = [], []
        for turn in turns:
            contacts.append(sim.step(torch.full((free.shape[0],), 0.22), turn))
            poses.append(sim.poses())
        runs[cull] = (torch.stack(contacts), torch.stack(poses))
    assert runs[True][0].any(0).float().mean() > 0.3  # many robots touch something
    assert torch.equal(runs[True][0], runs[False][0])
    assert torch.equal(runs[True][1], runs[False][1])


def test_a_trainers_step_reads_nothing_on_the_host_off_the_cpu(monkeypatch: pytest.MonkeyPatch) -> None:
    """With the trainers' settings (actions trusted) and the contact check a GPU runs (no culling), a
    step of the task between episode ends never reads a device value on the host: on CUDA each read
    would wait for the device."""
    monkeypatch.setattr(TorchSimulator, "CULL_CONTACTS_ON", ())
    task = NavTask(load_world("second"), EnvConfig(), 32, seed=3, check_actions=False)
    assert not task.sim.cull_contacts
    task.reset()
    reads: list[str] = []

    def counted(name: str, original: Callable) -> Callable:
        def read(self: torch.Tensor, *args: object, **kwargs: object) -> object:
            reads.append(name)
            return original(self, *args, **kwargs)

        return read

    for name in ("item", "tolist", "__bool__", "__int__", "__float__", "__index__", "nonzero"):
        monkeypatch.setattr(torch.Tensor, name, counted(name, getattr(torch.Tensor, name)))
    for _ in range(5):  # well before the 500-step limit; a robot reaching a wall ends only its own episode
        task.step(torch.full((32,), 2))
    monkeypatch.undo()
    assert reads == []
