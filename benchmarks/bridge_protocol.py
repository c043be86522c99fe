"""The test protocol over the ROS 2 wire against the in-process protocol, for one checkpoint and world.

Three measurements of the same greedy policy (epsilon 0, so that only the wire and the sensor differ):
* in process: ``launch/evaluate.py`` (24 rays at the training angles, the task's own step);
* over the wire, on the simulated clock: ``tb3rl-sim-robot real_time_factor=0`` (lockstep) and
  ``tb3rl-drive protocol=<world>`` in two processes over loopback DDS (360 LDS-01 rays reduced to 24);
* over the wire in real time: the same at ``real_time_factor=1`` (the command lands up to one period late).
It also prints the quantisation bound: the 24 beams picked from 360 rays against rays cast at the exact
training angles, over the world's free poses. Outputs under ``--out``.

    python benchmarks/bridge_protocol.py --checkpoint <run>/checkpoint.pt --world first --trials 25 \
        --realtime-trials 1 --out outputs/bridge/first
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def run(program: str, args: list[str], env: dict[str, str]) -> subprocess.CompletedProcess:
    result = subprocess.run(
        [sys.executable, str(ROOT / "launch" / program), *args], env=env, capture_output=True, text=True
    )
    if result.returncode != 0:
        sys.exit(f"{program}: {(result.stderr.strip().splitlines() or ['failed'])[-1]}")
    return result


def over_the_wire(checkpoint: str, world: str, trials: int, factor: float, out: Path, domain: int) -> dict:
    """The protocol with the simulated robot at ``factor`` (0: lockstep); drive's summary plus body contacts."""
    from tb3rl.bridge.config import DdsConfig
    from tb3rl.bridge.dds import network_uri

    env = {**os.environ, "CYCLONEDDS_URI": network_uri(DdsConfig())}  # loopback only
    robot_dir, drive_dir = out / f"robot_rtf{factor:g}", out / f"drive_rtf{factor:g}"
    robot_args = [
        f"world={world}",
        f"real_time_factor={factor}",
        f"dds.domain_id={domain}",
        f"hydra.run.dir={robot_dir}",
    ]
    robot = subprocess.Popen(
        [sys.executable, str(ROOT / "launch" / "sim_robot.py"), *robot_args],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        args = [f"checkpoint={checkpoint}", f"protocol={world}", f"trials_per_goal={trials}", "record=false"]
        args += [f"use_sim_time={'true' if factor == 0 else 'false'}", f"dds.domain_id={domain}"]
        run("drive.py", [*args, f"hydra.run.dir={drive_dir}"], env)
    finally:
        robot.terminate()
        robot.wait(timeout=60)
    summary = json.loads((drive_dir / "protocol.json").read_text())
    placements = json.loads((robot_dir / "contacts.json").read_text())[1:]  # the first is the robot's spawn
    touched = [p["touched"] for p in placements[: len(summary["trial_outcomes"])]]
    summary["body_contacts"] = sum(touched)
    summary["contacts_judged_otherwise"] = sum(
        t and trial["outcome"] != "collision" for t, trial in zip(touched, summary["trial_outcomes"], strict=False)
    )
    return summary


def in_process(checkpoint: str, world: str, trials: int, out: Path) -> dict:
    folder = out / "in_process"
    args = [f"checkpoint={checkpoint}", f"world={world}", "eval.epsilon=0", f"eval.trials_per_goal={trials}"]
    run("evaluate.py", [*args, f"out_dir={folder}", f"hydra.run.dir={out}/in_process_hydra"], dict(os.environ))
    return json.loads((folder / "results.json").read_text())["eval"]


def quantisation(world_name: str, poses: int = 2000) -> dict[str, float]:
    """|picked - exact| over beams and free poses, noise off: the 360-ray reduction against training's rays."""
    import numpy as np
    import torch

    from tb3rl import robot
    from tb3rl.bridge.core import Contract, Scan, scan_to_beams
    from tb3rl.envs.config import EnvConfig
    from tb3rl.sim.geometry import WorldGeometry
    from tb3rl.sim.torch_sim import TorchSimulator
    from tb3rl.worlds import load_world

    world, config = load_world(world_name), EnvConfig()
    contract = Contract.from_env(config)
    generator = torch.Generator().manual_seed(0)
    box = world.arena
    low, high = torch.tensor([box.x[0], box.y[0], -math.pi]), torch.tensor([box.x[1], box.y[1], math.pi])
    candidates = low + (high - low) * torch.rand(poses * 4, 3, generator=generator, dtype=torch.float64)
    free = WorldGeometry.from_world(world).clearance(candidates[:, :2].float()) > robot.BODY_RADIUS + 0.05
    chosen = candidates[free][:poses]
    sim = TorchSimulator(world, len(chosen), dtype=torch.float64)
    sim.reset(torch.arange(len(chosen)), chosen)
    rays = sim.scan_at(torch.arange(360, dtype=torch.float64) * (2 * math.pi / 360)).numpy()
    exact = sim.scan().numpy()

    def substitute(r: np.ndarray) -> np.ndarray:
        r = np.where(r > config.lidar_range_max, config.lidar_beyond_range_value, r)
        return np.where(r < config.lidar_range_min, config.lidar_below_range_value, r)

    lds01 = np.where(np.isfinite(rays), rays, 0.0).astype(np.float32)  # no return: 0.0
    picked = np.stack([scan_to_beams(Scan(0.0, 2 * math.pi / 360, 0.12, 3.5, r), contract) for r in lds01])
    error = np.abs(picked - substitute(exact))
    return {"poses": len(chosen), "median_m": float(np.median(error)), "p95_m": float(np.quantile(error, 0.95)),
            "max_m": float(error.max())}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--checkpoint", required=True)
    parser.add_argument("--world", required=True)
    parser.add_argument("--trials", type=int, default=25, help="trials per goal, in process and on the simulated clock")
    parser.add_argument("--realtime-trials", type=int, default=1, help="trials per goal in real time")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--domain", type=int, default=42)
    args = parser.parse_args()
    from tb3rl.numerics import pin_numerics

    pin_numerics()
    rows = {
        "in process": in_process(args.checkpoint, args.world, args.trials, args.out),
        "wire, simulated clock": over_the_wire(args.checkpoint, args.world, args.trials, 0.0, args.out, args.domain),
        "wire, real time": over_the_wire(args.checkpoint, args.world, args.realtime_trials, 1.0, args.out, args.domain),
    }
    bound = quantisation(args.world)
    columns = ["trials", "SR (%)", "ET all (s)", "ET successes (s)", "collisions", "timeouts", "contacts", "wall (s)"]
    print(f"| {args.world} | " + " | ".join(columns) + " |")
    print("|---" * (len(columns) + 1) + "|")
    for name, s in rows.items():
        outcomes = [t["outcome"] for t in s["trial_outcomes"]]
        cells = [s["trials"], f"{100 * s['success_rate']:.0f}", f"{s['time_mean_all']:.2f} +- {s['time_std_all']:.2f}"]
        cells += [f"{s['time_mean_success']:.2f}", outcomes.count("collision"), outcomes.count("timeout")]
        cells += [s.get("body_contacts", "-"), f"{s['wall_seconds']:.0f}" if "wall_seconds" in s else "-"]
        print(f"| {name} | " + " | ".join(map(str, cells)) + " |")
    print(f"quantisation over {bound['poses']} free poses: |360-ray pick - exact training ray| median "
          f"{bound['median_m']:.4f} m, 95th percentile {bound['p95_m']:.4f} m, max {bound['max_m']:.3f} m")  # fmt: skip
    (args.out / "summary.json").write_text(json.dumps({"rows": rows, "quantisation": bound}, indent=1))


if __name__ == "__main__":
    main()
