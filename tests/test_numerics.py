"""The same numbers on every x86 CPU: the programs pin MKL's and ATen's kernels (tb3rl.numerics), and under
them a stacked product gives a member the same bits in any population as alone."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from tb3rl.numerics import FAST_WARNING, MODE_VARIABLE, MODES, USER_SET, stacked_products_invariant

# the authors' 26-256-256-5 network and the dueling head's 6 outputs, at the replay's batch of 64
LAYERS = [(26, 256, 256, 5), (26, 256, 256, 6)]
POPULATIONS = (2, 3, 5, 10, 30)


def test_the_suite_runs_on_the_programs_numerics() -> None:
    mode = os.environ.get(MODE_VARIABLE, "portable")
    for name, value in MODES[mode].items():  # a variable given to the suite (an emulation) is kept
        assert os.environ[name] == value or name in USER_SET


@pytest.mark.parametrize("layers", LAYERS)
def test_stacked_products_give_a_member_the_same_bits_in_any_population(layers: tuple[int, ...]) -> None:
    assert stacked_products_invariant(layers, 64, POPULATIONS) == []


_CHILD = (
    "import json, torch; from tb3rl.numerics import stacked_products_invariant as s, products_fingerprint as f; "
    "torch.set_num_threads(1); print(json.dumps([torch.backends.cpu.get_cpu_capability(), "
    "s((26, 256, 256, 5), 64, (2, 3, 10)), f((26, 256, 256, 5), 64, 10)]))"
)
# the portable mode's products of the authors' network, as an AMD EPYC (AVX-512) gives them; runs of the
# whole trainer gave the same bytes on an Intel Xeon (AVX-512) and this CPU, so every x86-64 CPU with AVX2
# must give these bits too
PORTABLE_PRODUCTS = "3f218b33ce9097c63fa4eb2a652585686d552a569559643bef26471de56b8cfc"


@pytest.mark.parametrize(
    "emulated",
    [
        {"MKL_ENABLE_INSTRUCTIONS": "AVX2"},  # what an AVX2-only CPU (the AMD EPYC) gets from MKL
        {"MKL_ENABLE_INSTRUCTIONS": "AVX2", "ATEN_CPU_CAPABILITY": "default"},
        {"MKL_ENABLE_INSTRUCTIONS": "SSE4_2"},
    ],
)
def test_the_pinned_numerics_hold_on_emulated_instruction_sets(emulated: dict[str, str]) -> None:
    """Each emulated CPU in a fresh process under the default pinning: products invariant and bit for bit
    the recorded ones, ATen's pinned kernels in use (a capability the user set is kept)."""
    env = {k: v for k, v in os.environ.items() if k not in MODES["portable"]}
    env = {**env, **emulated, **{k: v for k, v in MODES["portable"].items() if k not in emulated}}
    out = subprocess.run([sys.executable, "-c", _CHILD], env=env, capture_output=True, text=True, check=True).stdout
    capability, failures, fingerprint = json.loads(out)
    assert failures == []
    assert fingerprint == PORTABLE_PRODUCTS  # the same bits as on the CPU that recorded them
    assert capability == ("DEFAULT" if emulated.get("ATEN_CPU_CAPABILITY") == "default" else "AVX2")


def test_the_fast_mode_says_its_numbers_are_this_machines() -> None:
    code = "from tb3rl.numerics import pin_numerics; import os; print(pin_numerics(), os.environ['MKL_CBWR'])"
    env = {k: v for k, v in os.environ.items() if k not in MODES["portable"]}
    result = subprocess.run(
        [sys.executable, "-c", code], env={**env, MODE_VARIABLE: "fast"}, capture_output=True, text=True, check=True
    )
    assert result.stdout.split() == ["fast", "AUTO"] and result.stderr.strip() == FAST_WARNING
    bad = subprocess.run(
        [sys.executable, "-c", code], env={**env, MODE_VARIABLE: "quick"}, capture_output=True, text=True
    )
    assert bad.returncode == 1 and bad.stderr.strip().startswith(f"error: {MODE_VARIABLE}: 'quick'")
