"""How much of a population sweep's stepping went to members whose own budget had already ended.

A population steps all its members until the last one finishes (the finished ones idle along):
this reads a sweep's run folders and prints, per population, the share of agent-steps spent on
finished members, to decide whether shrinking populations as members finish would pay.

    python benchmarks/population_idle.py outputs/sweeps/paper_population/main
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep", type=Path)
    args = parser.parse_args()
    populations: dict[tuple, list[int]] = defaultdict(list)
    for results_path in sorted(args.sweep.glob("*/results.json")):
        results = json.loads(results_path.read_text())
        timing = json.loads((results_path.parent / "timing.json").read_text())
        populations[(results["world"], tuple(timing["population"]))].append(results["counters"]["frames"])
    stepped = useful = 0
    print(f"{'world':8} {'seeds':32} {'members':>7} {'idle share':>10}")
    for (world, seeds), frames in sorted(populations.items()):
        stepped += len(frames) * max(frames)
        useful += sum(frames)
        print(f"{world:8} {list(seeds)!s:32} {len(frames):7d} {1 - sum(frames) / (len(frames) * max(frames)):10.1%}")
    print(f"all: {1 - useful / stepped:.1%} of {stepped} agent-steps went to members that had finished")


if __name__ == "__main__":
    main()
