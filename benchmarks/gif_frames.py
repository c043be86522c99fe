"""Milliseconds a frame of a trial's GIF (tb3rl.envs.render.save_trial_gif: drawing and encoding).

A synthetic trial of ``--frames`` poses with 24 beams in each ``--worlds`` world (moving cylinders
placed at each frame's clock), each the best of ``--repeats``.

    python benchmarks/gif_frames.py [--worlds second robotis_stage4] [--frames 100] [--repeats 3]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path


def frame_milliseconds(world_name: str, frames: int) -> float:
    from tb3rl.envs.render import save_trial_gif
    from tb3rl.worlds import load_world

    world = load_world(world_name)
    poses = [(0.01 * i, 0.005 * i, 0.05 * i) for i in range(frames)]
    observations = [[1.0] * 24 + [0.0, 1.0] for _ in range(frames)]
    clocks = [0.2 * i for i in range(frames)] if world.moving else None
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        save_trial_gif(world, poses, observations, (1.0, 1.0), Path(folder) / "trial.gif", 0.2, 0.25, clocks)
        return 1000 * (time.perf_counter() - start) / frames


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--worlds", nargs="+", default=["second", "robotis_stage4"])
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    if args.frames < 1 or args.repeats < 1:
        parser.error("--frames and --repeats must be at least 1")
    for name in args.worlds:
        best = min(frame_milliseconds(name, args.frames) for _ in range(args.repeats))
        print(f"{name:<20}{best:>8.1f} ms a frame ({args.frames} frames, best of {args.repeats})")


if __name__ == "__main__":
    main()
