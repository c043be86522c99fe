"""Valid ranges of numeric config keys, kept with the schema fields they belong to.

``bounded(default, low, high)`` is a dataclass field whose metadata carries its range, so the
schema stays the one source of truth; :func:`check_ranges` walks a composed config against its
schema and names the first key out of range (NaN and infinities are out of every range).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from tb3rl.errors import ConfigError

MAX_SEED = 2**63 - 1  # torch's generators take a signed 64-bit seed


@dataclass(frozen=True)
class Range:
    low: float | None = None
    high: float | None = None
    low_open: bool = False  # low itself excluded
    high_open: bool = False

    def contains(self, value: float) -> bool:
        if not math.isfinite(value):
            return False
        if self.low is not None and (value <= self.low if self.low_open else value < self.low):
            return False
        return not (self.high is not None and (value >= self.high if self.high_open else value > self.high))

    def __str__(self) -> str:
        low = "-inf" if self.low is None else f"{self.low:g}"
        high = "inf" if self.high is None else f"{self.high:g}"
        left = "(" if self.low_open or self.low is None else "["
        right = ")" if self.high_open or self.high is None else "]"
        return f"{left}{low}, {high}{right}"


def bounded(
    default: Any,
    low: float | None = None,
    high: float | None = None,
    *,
    low_open: bool = False,
    high_open: bool = False,
) -> Any:
    """A schema field with a default and a valid range (``None``, where the type allows it, is always valid)."""
    metadata = {"range": Range(low, high, low_open, high_open)}
    if isinstance(default, list):
        return field(default_factory=lambda: list(default), metadata=metadata)
    return field(default=default, metadata=metadata)


def check_ranges(config: Mapping[str, Any], schema: type, prefix: str = "") -> None:
    """Raise a one-line ConfigError for a key the schema does not have (``+typo=1`` composes) or the first
    numeric value outside its field's range."""
    if isinstance(config, Mapping):
        names = {item.name for item in dataclasses.fields(schema)}
        unknown = sorted(str(key) for key in config if key not in names)
        if unknown:
            raise ConfigError(f"{prefix}{unknown[0]}: not a setting (expected one of {sorted(names)})")
    for item in dataclasses.fields(schema):
        value = config.get(item.name) if isinstance(config, Mapping) else getattr(config, item.name, None)
        key = f"{prefix}{item.name}"
        nested = _nested_schema(item)
        if nested is not None and value is not None:
            check_ranges(value, nested, f"{key}.")
            continue
        bounds = item.metadata.get("range")
        if bounds is None or value is None or isinstance(value, bool):
            continue
        for element in value if isinstance(value, Sequence) and not isinstance(value, str) else [value]:
            if not isinstance(element, int | float) or not bounds.contains(float(element)):
                shown = list(value) if isinstance(value, Sequence) and not isinstance(value, str) else value
                raise ConfigError(f"{key}: {shown!r} is out of range; expected a number in {bounds}")


def _nested_schema(item: dataclasses.Field) -> type | None:
    """Dataclass fields built with default_factory=SomeConfig (``from __future__ import annotations``
    leaves the annotation a string, so the factory is what names the schema)."""
    factory = item.default_factory
    if factory is not dataclasses.MISSING and isinstance(factory, type) and dataclasses.is_dataclass(factory):
        return factory
    return None
