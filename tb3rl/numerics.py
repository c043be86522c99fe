"""The numerical paths a program pins before torch loads, so that a run's numbers hold on other CPUs.

Why: MKL picks its sgemm kernels by CPU (AVX-512 here, AVX2 on an AMD EPYC), and on an AMD EPYC its default
kernels for one stacked product of the network (the output layer's weight gradient) change with the batch
count, so a population member's numbers depended on its mates there. ATen picks its vector kernels by CPU
too. Two modes, chosen by ``TB3RL_NUMERICS`` (``benchmarks/numerics.py`` measures what each costs):

* ``portable`` (default): MKL's Conditional Numerical Reproducibility branch ``COMPATIBLE`` (SSE2 kernels,
  deterministic reductions, static scheduling: the one fixed branch MKL also honours on non-Intel CPUs) and
  ATen's AVX2 kernels (``ATEN_CPU_CAPABILITY=avx2``, what an AVX2-only CPU runs anyway): the same numbers on
  every x86-64 CPU with AVX2, Intel or AMD, for a fixed thread count.
* ``fast``: MKL's ``AUTO`` branch (the CPU's own kernels, still deterministic and independent of the batch
  count) and ATen's own choice: the same numbers from run to run and a member independent of its mates on
  one machine, but other numbers on another CPU family.

Covered: MKL's BLAS and ATen's CPU kernels. Not covered: oneDNN (capped at AVX2 by ``ONEDNN_MAX_CPU_ISA``,
not verified), kernels that ``torch.compile`` generates (``env.sim_compile``), a torch built on another BLAS,
and GPUs. A variable the user set already is left as it is. Programs call :func:`pin_numerics` (the console
scripts, ``launch/``, the test suite's conftest); ``import tb3rl`` does not, and library users can check their
process with :func:`stacked_products_invariant`.
"""

from __future__ import annotations

import functools
import itertools
import os
import sys
from collections.abc import Sequence

MODE_VARIABLE = "TB3RL_NUMERICS"
MODES = {
    "portable": {"MKL_CBWR": "COMPATIBLE", "ATEN_CPU_CAPABILITY": "avx2", "ONEDNN_MAX_CPU_ISA": "AVX2"},
    "fast": {"MKL_CBWR": "AUTO"},
}
USER_SET: set[str] = set()  # the mode's variables this process found set already (left as they were)
FAST_WARNING = (
    f"note: {MODE_VARIABLE}=fast: this CPU's own MKL and ATen kernels; the numbers are this machine's "
    "and differ on another CPU family"
)


def pin_numerics() -> str:
    """Set the mode's variables in this process's environment (inherited by the processes it spawns); the mode.
    Must run before torch loads: MKL and ATen read them once."""
    mode = os.environ.get(MODE_VARIABLE, "portable")
    if mode not in MODES:
        raise SystemExit(f"error: {MODE_VARIABLE}: '{mode}' is not a numerics mode (expected one of {sorted(MODES)})")
    if "torch" in sys.modules:  # a caller that loaded torch first (MKL and ATen have chosen already)
        print(f"note: {MODE_VARIABLE}: torch loaded before the numerics were pinned; left as it chose", file=sys.stderr)
        return mode
    for name, value in MODES[mode].items():
        if name in os.environ:
            USER_SET.add(name)
        os.environ.setdefault(name, value)
    if mode == "fast":
        print(FAST_WARNING, file=sys.stderr)
    return mode


def stacked_products_invariant(layer_sizes: Sequence[int], batch: int, members: Sequence[int]) -> list[str]:
    """The stacked products of an MLP with these layer sizes (the bias folded in as one more input row, as
    ``StackedQNetwork`` multiplies) that do not give a member the same bits in a population of P as alone:
    forward, weight gradient and input gradient of every layer, at every position of each P in ``members``.
    Alone is a batch of two (a member and its copy), as the trainer pads a population of one. [] where all hold."""
    import torch

    generator = torch.Generator().manual_seed(0)
    failures = []
    for i, (inputs, outputs) in enumerate(itertools.pairwise(layer_sizes)):
        shapes = {
            "forward": ((batch, inputs + 1), (inputs + 1, outputs)),
            "weight gradient": ((inputs + 1, batch), (batch, outputs)),
            "input gradient": ((batch, outputs), (outputs, inputs + 1)),
        }
        for name, (left, right) in shapes.items():
            size = max(members)
            a = torch.randn(size, *left, generator=generator)
            b = torch.randn(size, *right, generator=generator)
            alone = [torch.bmm(a[[p, p]], b[[p, p]])[0] for p in range(size)]
            for count in members:
                together = torch.bmm(a[:count], b[:count])
                if not all(torch.equal(together[p], alone[p]) for p in range(count)):
                    failures.append(f"layer {i} {name} [{count}, {left[0]}, {left[1]}] x [{right[0]}, {right[1]}]")
    return failures


def products_fingerprint(layer_sizes: Sequence[int], batch: int, members: int) -> str:
    """A hash of the stacked products of an MLP with these layer sizes (forward, weight gradient and input
    gradient of every layer, ``members`` matrices each) on fixed inputs: equal on two machines only where
    their kernels give the same bits, which the portable mode claims for every x86-64 CPU with AVX2. The
    inputs are uniform draws (a serial generator, unlike randn's vectorised one, so the same on every CPU)."""
    import hashlib

    import torch

    generator, digest = torch.Generator().manual_seed(0), hashlib.sha256()

    def draw(*shape: int) -> torch.Tensor:
        return torch.rand(members, *shape, generator=generator) - 0.5

    for inputs, outputs in itertools.pairwise(layer_sizes):
        digest.update(torch.bmm(draw(batch, inputs + 1), draw(inputs + 1, outputs)).numpy().tobytes())
        digest.update(torch.bmm(draw(batch, inputs + 1).transpose(1, 2), draw(batch, outputs)).numpy().tobytes())
        digest.update(torch.bmm(draw(batch, outputs), draw(inputs + 1, outputs).transpose(1, 2)).numpy().tobytes())
    return digest.hexdigest()


@functools.cache
def invariance_warning(layer_sizes: tuple[int, ...], batch: int, population: int) -> str | None:
    """The trainer's start-up self-test at a run's real shapes (once a process): one line where a member
    in a population of this size (or, for one member, of a few sizes) would not get the bits it gets alone."""
    sizes = (population,) if population > 1 else (2, 3, 10)
    failures = stacked_products_invariant(layer_sizes, batch, sizes)
    if not failures:
        return None
    return (
        f"warning: stacked products differ with the population's size on this machine ({failures[0]}; "
        f"{len(failures)} of them): a member's numbers depend on its mates here ({MODE_VARIABLE}="
        f"{os.environ.get(MODE_VARIABLE, 'portable')}, MKL_CBWR={os.environ.get('MKL_CBWR', 'unset')})"
    )
