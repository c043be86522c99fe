"""What each value-based variant costs the population trainer: agent-steps/s of a P-member
population (benchmarks/population.py's measurement, each in its own process, side by side in one
run) with the plain uniform one-step update and with each part the population trainer stacks.

    python benchmarks/population_variants.py [--members 10] [--frames 2000] [--warmup 600] [--only c51 rainbow]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

VARIANTS = {
    "DQN, uniform one-step (the authors')": [],
    "3-step returns (algo.n_step=3)": ["algo.n_step=3"],
    "prioritised replay": ["replay_buffer=prioritized"],
    "dueling head": ["network=dueling"],
    "ddqn_dueling_per": ["algo=ddqn_dueling_per"],
    "noisy layers (network=noisy)": ["network=noisy"],
    "C51 (algo=c51)": ["algo=c51"],
    "rainbow (algo=rainbow)": ["algo=rainbow"],
}


def rate(members: int, frames: int, warmup: int, overrides: list[str]) -> dict[str, float]:
    command = [sys.executable, str(Path(__file__).with_name("population.py")), "--one", "population", str(members)]
    command += [f"--frames={frames}", f"--warmup={warmup}", *[f"--override={o}" for o in overrides]]
    output = subprocess.run(command, capture_output=True, text=True, check=True).stdout
    return json.loads(output.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--members", type=int, default=10)
    parser.add_argument("--frames", type=int, default=2000, help="frames per member, measured after the warm-up")
    parser.add_argument("--warmup", type=int, default=600)
    parser.add_argument("--only", nargs="+", default=None, help="variants whose name contains one of these (and plain)")
    args = parser.parse_args()
    chosen = {
        name: overrides
        for i, (name, overrides) in enumerate(VARIANTS.items())
        if i == 0 or args.only is None or any(word in name for word in args.only)
    }
    results = {name: rate(args.members, args.frames, args.warmup, o) for name, o in chosen.items()}
    base = next(iter(results.values()))["agent_steps_per_second"]
    print(f"P={args.members}, first world, one thread")
    print(f"{'variant':<38}{'agent-steps/s':>15}{'x plain':>9}{'peak MiB':>10}")
    for name, result in results.items():
        speed = result["agent_steps_per_second"]
        print(f"{name:<38}{speed:>15.0f}{speed / base:>9.2f}{result['peak_rss_mib']:>10.0f}")


if __name__ == "__main__":
    main()
