"""Host reads of device values per population training step, by call site.

On CUDA each such read (``item``, ``tolist``, a tensor's truth value, ``nonzero``, ...) waits for
the device to finish its queued work; on the CPU they cost nothing, so they can be counted here
without a GPU: the Tensor methods that read values are wrapped while the steps after ``--warmup``
run (logging, evaluation and checkpoints are switched off, so only the loop's own reads count).
``--as-on-gpu`` makes the choices the trainer makes off the CPU (every robot checked for contact,
not only those near something), so the count is what a GPU would wait for.

    python benchmarks/host_reads.py [--members 10] [--frames 600] [--warmup 200] [--override algo=ddqn] [--as-on-gpu]
"""

from __future__ import annotations

import argparse
import collections
import sys
import tempfile
import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import torch

READS = ("item", "tolist", "numpy", "__bool__", "__int__", "__float__", "__index__", "nonzero")


@contextmanager
def counted_reads(counts: collections.Counter, enabled: Callable[[], bool]) -> Iterator[None]:
    """Count each wrapped Tensor method's calls by the first caller outside torch itself."""
    originals = {name: getattr(torch.Tensor, name) for name in READS}

    def wrapper(name: str, original: Callable) -> Callable:
        def read(self: torch.Tensor, *args: object, **kwargs: object) -> object:
            if enabled():
                caller = next(f for f in reversed(traceback.extract_stack()[:-1]) if "/torch/" not in f.filename)
                site = caller.filename.split("site-packages/")[-1].split(str(Path.cwd()) + "/")[-1]
                counts[(name, f"{site}:{caller.lineno}")] += 1
            return original(self, *args, **kwargs)

        return read

    for name, original in originals.items():
        setattr(torch.Tensor, name, wrapper(name, original))
    try:
        yield
    finally:
        for name, original in originals.items():
            setattr(torch.Tensor, name, original)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--members", type=int, default=10)
    parser.add_argument("--frames", type=int, default=600, help="frames per member, counted after the warm-up")
    parser.add_argument("--warmup", type=int, default=200)
    parser.add_argument("--override", action="append", default=[], help="a Hydra override for every member")
    parser.add_argument("--as-on-gpu", action="store_true", help="the simulator's choices off the CPU")
    args = parser.parse_args()
    if args.members < 1 or args.frames < 1 or args.warmup < 0:
        parser.error("--members and --frames must be at least 1, --warmup at least 0")

    from tb3rl.config import compose_config
    from tb3rl.population import trainer
    from tb3rl.sim.torch_sim import TorchSimulator

    torch.set_num_threads(1)
    if args.as_on_gpu:
        TorchSimulator.CULL_CONTACTS_ON = ()
    steps, counting, counts = [0], [False], collections.Counter()
    store = trainer.Population.store

    def counted_store(self: trainer.Population, data: object) -> None:
        steps[0] += 1
        counting[0] = args.warmup < steps[0] <= args.warmup + args.frames
        store(self, data)

    trainer.Population.store = counted_store  # type: ignore[method-assign]
    with tempfile.TemporaryDirectory() as root, counted_reads(counts, lambda: counting[0]):
        settings = ["train.episodes=null", f"train.frames={args.warmup + args.frames + 1}", "train.progress=false"]
        settings += ["train.log_every_frames=100000", "train.checkpoint_every_episodes=0", "eval.trials_per_goal=1"]
        settings += ["train.eval_every_episodes=100000", "train.learning_starts=64"]
        cfgs = [
            compose_config([*args.override, *settings, f"seed={seed}", f"run_dir={root}/{seed}"])
            for seed in range(1, args.members + 1)
        ]
        trainer.train_population(cfgs)
    setting = (" ".join(args.override) or "defaults") + (", as on a GPU" if args.as_on_gpu else "")
    print(f"P={args.members} {setting}: host reads a step over {args.frames} steps")
    for (name, site), count in sorted(counts.items(), key=lambda item: -item[1]):
        print(f"{count / args.frames:8.3f}  {name:<10} {site}")
    print(f"{sum(counts.values()) / args.frames:8.3f}  in all")


if __name__ == "__main__":
    sys.exit(main())
