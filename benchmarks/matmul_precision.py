"""What lower-precision matmuls would buy the population trainer on this CPU (AMX bf16 tiles).

The stacked update is matmul-bound (benchmarks/README.md): this times the P-member batched matmul
of the 256 x 256 layer over one update's rows (three forwards of 64) in float32, in bfloat16
tensors, under CPU autocast, and with PyTorch's ``set_float32_matmul_precision("medium")`` (float32
tensors, bf16 arithmetic inside oneDNN); then one whole stacked update with its matmuls in float32
and in bfloat16; with ``--population``, also the whole lockstep step of a P-member population
(tb3rl's trainer, first world) at "highest" (the default) and "medium".

    python benchmarks/matmul_precision.py [--members 10] [--population]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import torch

ROWS, WIDTH = 3 * 64, 256  # an update's three forwards of a batch of 64; the authors' hidden width


def milliseconds(function, repeats: int = 200) -> float:
    for _ in range(20):
        function()
    start = time.perf_counter()
    for _ in range(repeats):
        function()
    return (time.perf_counter() - start) / repeats * 1e3


def matmul_rows(members: int) -> list[tuple[str, float]]:
    x, w = torch.randn(members, ROWS, WIDTH + 1), torch.randn(members, WIDTH + 1, WIDTH)
    xb, wb = x.to(torch.bfloat16), w.to(torch.bfloat16)
    rows = [("float32", milliseconds(lambda: torch.bmm(x, w)))]
    rows.append(("bfloat16 tensors", milliseconds(lambda: torch.bmm(xb, wb))))

    def autocast() -> None:
        with torch.autocast("cpu", dtype=torch.bfloat16):
            torch.bmm(x, w)

    rows.append(("float32 under autocast(bfloat16)", milliseconds(autocast)))
    torch.set_float32_matmul_precision("medium")
    rows.append(('float32, matmul precision "medium"', milliseconds(lambda: torch.bmm(x, w))))
    torch.set_float32_matmul_precision("highest")
    return rows


def stacked_update_ms(members: int, dtype: torch.dtype | None, repeats: int = 200) -> float:
    """One DQN update of P stacked 26-256-256-5 networks (the trainer's shapes: a forward with
    gradient, two without, fused Adam) with every matmul in float32 or cast to ``dtype``: what the
    matmuls' speed-up leaves after the casts, the backward and the optimiser."""
    shapes = [(27, 256), (257, 256), (257, 5)]
    online = [(0.1 * torch.randn(members, i, o)).requires_grad_() for i, o in shapes]
    target = [w.detach().clone() for w in online]
    optimizer = torch.optim.Adam(online, lr=1e-3, fused=True)

    def forward(x: torch.Tensor, weights: list[torch.Tensor]) -> torch.Tensor:
        ones = x.new_ones((*x.shape[:-1], 1))
        for i, weight in enumerate(weights):
            rows = torch.cat((x, ones), -1)
            x = torch.bmm(rows, weight) if dtype is None else torch.bmm(rows.to(dtype), weight.to(dtype)).float()
            x = torch.relu(x) if i < len(weights) - 1 else x
        return x

    def update() -> None:
        observation, following = torch.randn(members, 64, 26), torch.randn(members, 64, 26)
        q = forward(observation, online)[..., 0]
        with torch.no_grad():
            value = forward(following, target).max(-1).values
            forward(following, online).argmax(-1)  # Double DQN's action choice
        optimizer.zero_grad()
        ((q - value) ** 2).mean(1).sum().backward()
        optimizer.step()

    return milliseconds(update, repeats)


def population_rate(members: int, precision: str) -> float:
    """Agent-steps/s of a population (benchmarks/population.py's measurement, in its own process)."""
    command = [sys.executable, str(Path(__file__).with_name("population.py")), "--one", "population", str(members)]
    command += ["--frames=2000", "--warmup=600", f"--matmul-precision={precision}"]
    output = subprocess.run(command, capture_output=True, text=True, check=True).stdout
    return json.loads(output.strip().splitlines()[-1])["agent_steps_per_second"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--members", type=int, default=10)
    parser.add_argument("--population", action="store_true", help="also time whole population steps")
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.set_flush_denormal(True)  # as the population trainer does (Adam moments of dead units)
    flops = 2 * args.members * ROWS * (WIDTH + 1) * WIDTH
    rows = matmul_rows(args.members)
    base = rows[0][1]
    print(f"P={args.members} batched matmul [{ROWS} x {WIDTH + 1}] x [{WIDTH + 1} x {WIDTH}], one thread")
    print(f"{'arithmetic':<38}{'ms':>8}{'GFLOP/s':>10}{'speed-up':>10}")
    for name, ms in rows:
        print(f"{name:<38}{ms:>8.3f}{flops / ms / 1e6:>10.0f}{base / ms:>9.1f}x")
    fp32, bf16 = stacked_update_ms(args.members, None), stacked_update_ms(args.members, torch.bfloat16)
    print(
        f"P={args.members} stacked update: float32 {fp32:.2f} ms, bfloat16 matmuls {bf16:.2f} ms ({fp32 / bf16:.2f}x)"
    )
    if args.population:
        for precision in ("highest", "medium"):
            rate = population_rate(args.members, precision)
            print(f"population P={args.members}, matmul precision {precision}: {rate:.0f} agent-steps/s")


if __name__ == "__main__":
    main()
