"""The arithmetic limit of a population step, and where a step's time goes (used by population.py).

The limit: a member's update needs ``update_flops`` floating-point operations (the products of its
forwards and its backward), and the device multiplies at the best rate it reaches on the update's
largest stacked product at the members' batch (``product_rate``); at one update an agent-step, P
members cannot take more than ``rate / update_flops`` agent-steps/s together.
"""

from __future__ import annotations

import itertools
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import torch

PRODUCT_OPS = ("aten::bmm", "aten::baddbmm", "aten::mm", "aten::addmm")  # what the profiler calls the products


def layer_shapes(cfg: Any, num_inputs: int = 26, num_actions: int = 5) -> list[tuple[int, int]]:
    """(inputs + 1 bias row, outputs) of each product of one member's network, as the stacked network
    lays them (a dueling head's value and advantages are one product)."""
    network, algo = cfg.network, cfg.algo
    outputs = num_actions * (algo.support.atoms if algo.loss.distributional else 1)
    if network.head == "dueling":
        outputs = num_actions + 1
    sizes = [num_inputs, *network.hidden_sizes, outputs]
    return [(a + 1, b) for a, b in itertools.pairwise(sizes)]


def update_flops(cfg: Any, batch: int) -> float:
    """One member's update: the online forward on s, the target's on s' (and the online one on s' for
    Double DQN and C51), and the backward: every weight gradient, and the input gradients of all but
    the first layer."""
    shapes = layer_shapes(cfg)
    forward = sum(2 * batch * rows * cols for rows, cols in shapes)
    input_gradients = sum(2 * batch * (rows - 1) * cols for rows, cols in shapes[1:])
    forwards = 3 if cfg.algo.loss.double_dqn or cfg.algo.loss.distributional else 2
    return forwards * forward + forward + input_gradients


def product_rate(cfg: Any, members: int, batch: int, repeats: int = 200) -> float:
    """FLOP/s: the best of ``repeats`` timings of the update's largest stacked product,
    [P, batch, rows] x [P, rows, cols], in this process (its threads and kernels)."""
    rows, cols = max(layer_shapes(cfg), key=lambda shape: shape[0] * shape[1])
    generator = torch.Generator().manual_seed(0)
    left = torch.randn(members, batch, rows, generator=generator)
    right = torch.randn(members, rows, cols, generator=generator)
    out = torch.empty(members, batch, cols)
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        torch.bmm(left, right, out=out)
        best = min(best, time.perf_counter() - start)
    return 2 * members * batch * rows * cols / best


@contextmanager
def timed_calls(target: Any, names: dict[str, str], totals: dict[str, float]) -> Iterator[None]:
    """Add the wall-clock of ``target``'s methods ``names`` (method -> part) to ``totals`` while inside."""
    originals = {method: getattr(target, method) for method in names}
    own = {method: method in vars(target) for method in names}  # a module's function, not a class's method

    def timer(method: str, call: Callable) -> Callable:
        def wrapped(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            try:
                return call(*args, **kwargs)
            finally:
                totals[names[method]] += time.perf_counter() - start

        return wrapped

    for method, call in originals.items():
        setattr(target, method, timer(method, call))
    try:
        yield
    finally:
        for method, call in originals.items():
            if own[method]:
                setattr(target, method, call)
            else:
                delattr(target, method)  # the instance attribute goes; the class's method shows again


def step_breakdown(population: Any, steps: int, warmup: int) -> dict[str, float]:
    """Milliseconds per population step by part, over ``steps`` batches after ``warmup``: the loop of
    ``Population.run`` (collect, record and store, learn, periodic work), each part timed around its
    named call; the products from a profiled run of a quarter as many steps (acting's included)."""
    from tb3rl.population import stacked

    totals: dict[str, float] = defaultdict(float)
    learner, replay = population.learner, population.replay
    sampling = "sample_weighted" if hasattr(replay, "sample_weighted") else "sample"
    batches, started = iter(population.collector), time.perf_counter()

    def run(count: int) -> None:
        for _ in range(count):
            start = time.perf_counter()
            batch = next(batches).reshape(population.size, population.num_envs, population.steps)
            totals["collector and environment"] += time.perf_counter() - start
            for step in range(population.steps):
                population.take_step(batch[..., step])
            population.learn()
            population.periodic_work(started)

    run(warmup)
    profiled = max(steps // 4, 1)
    with torch.profiler.profile(activities=[torch.profiler.ProfilerActivity.CPU]) as profile:
        run(profiled)
    products = sum(e.self_cpu_time_total for e in profile.key_averages() if e.key in PRODUCT_OPS) / 1e6 / profiled
    totals.clear()
    with (
        timed_calls(population, {"learn": "learn", "periodic_work": "logging", "take_step": "record"}, totals),
        timed_calls(replay, {sampling: "sampling"}, totals),
        timed_calls(learner, {"dropout_masks": "dropout", "update": "update"}, totals),
        timed_calls(stacked, {"clip_per_member": "clip"}, totals),
        timed_calls(learner.optimizer, {"step": "adam"}, totals),
    ):
        start = time.perf_counter()
        run(steps)
        totals["step"] = time.perf_counter() - start
    ms = {part: 1000 * seconds / steps for part, seconds in totals.items()} | {"products": 1000 * products}
    return {
        "products (acting's too)": ms["products"],
        "dropout masks": ms.get("dropout", 0.0),
        "replay sampling": ms.get("sampling", 0.0),
        "adam": ms.get("adam", 0.0),
        "clipping": ms.get("clip", 0.0),
        "loss and other elementwise": ms.get("update", 0.0)
        - ms["products"]
        - ms.get("adam", 0.0)
        - ms.get("clip", 0.0),
        "learn's own (epsilon, counters)": ms.get("learn", 0.0)
        - sum(ms.get(k, 0.0) for k in ("update", "sampling", "dropout")),
        "record and store": ms.get("record", 0.0),
        "collector and environment": ms.get("collector and environment", 0.0),
        "logging and periodic work": ms.get("logging", 0.0),
        "whole step": ms["step"],
    }
