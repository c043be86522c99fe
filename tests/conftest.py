"""Fixtures shared by the tests."""

from __future__ import annotations

import pytest

from tb3rl.numerics import pin_numerics

pin_numerics()  # before any test module imports torch: the suite runs on the programs' numerics

from .helpers import BACKENDS  # noqa: E402 (after the numerics are pinned)


@pytest.fixture(params=BACKENDS)
def backend(request: pytest.FixtureRequest) -> str:
    return request.param
