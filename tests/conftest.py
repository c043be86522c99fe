"""Fixtures shared by the tests."""

from __future__ import annotations

import pytest

from .helpers import BACKENDS


@pytest.fixture(params=BACKENDS)
def backend(request: pytest.FixtureRequest) -> str:
    return request.param
