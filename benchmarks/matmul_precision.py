"""What lower-precision matmuls would buy the population trainer on this CPU (AMX bf16 tiles).

The stacked update is matmul-bound (benchmarks/README.md): this times the P-member batched matmul
of the 256 x 256 layer over one update's rows (three forwards of 64) in float32, in bfloat16
tensors, under CPU autocast, and with PyTorch's ``set_float32_matmul_precision("medium")`` (float32
tensors, bf16 arithmetic inside oneDNN); with ``--population``, also the whole lockstep step of a
P-member population (tb3rl's trainer, first world) at "highest" (the default) and "medium".

    python benchmarks/matmul_precision.py [--members 10] [--population]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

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


def population_rate(members: int, precision: str) -> float:
    """Agent-steps/s of a population in a fresh process (benchmarks/population.py's measurement)."""
    code = (
        "import sys, json, torch; sys.path.insert(0, 'benchmarks'); from population import measure_population; "
        f"torch.set_num_threads(1); torch.set_float32_matmul_precision('{precision}'); "
        f"print(json.dumps(measure_population({members}, 2000, 600, True)))"
    )
    output = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return json.loads(output.strip().splitlines()[-1])["agent_steps_per_second"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--members", type=int, default=10)
    parser.add_argument("--population", action="store_true", help="also time whole population steps")
    args = parser.parse_args()
    torch.set_num_threads(1)
    flops = 2 * args.members * ROWS * (WIDTH + 1) * WIDTH
    rows = matmul_rows(args.members)
    base = rows[0][1]
    print(f"P={args.members} batched matmul [{ROWS} x {WIDTH + 1}] x [{WIDTH + 1} x {WIDTH}], one thread")
    print(f"{'arithmetic':<38}{'ms':>8}{'GFLOP/s':>10}{'speed-up':>10}")
    for name, ms in rows:
        print(f"{name:<38}{ms:>8.3f}{flops / ms / 1e6:>10.0f}{base / ms:>9.1f}x")
    if args.population:
        for precision in ("highest", "medium"):
            rate = population_rate(args.members, precision)
            print(f"population P={args.members}, matmul precision {precision}: {rate:.0f} agent-steps/s")


if __name__ == "__main__":
    main()
