"""The periodic work of a training loop (log, evaluate, checkpoint) as a table, not as branches.

A row runs its action each time a counter (frames or episodes) passes a multiple of its period;
its next due value is derived from the counters, so a resumed run keeps the same cadence.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field


def next_multiple(value: int, every: int | None) -> int | None:
    """The first multiple of ``every`` above ``value``; None when the work is off (every 0 or None)."""
    if not every:
        return None
    return (value // every + 1) * every


@dataclass
class Every:
    """Run ``action`` when ``counters[unit]`` reaches the next multiple of ``period``; an action that
    returns True asks the loop to stop (a periodic evaluation that reached the target)."""

    unit: str  # a key of the counters: "frames" or "episodes"
    period: int | None
    action: Callable[[], bool | None]
    due: int | None = field(default=None, init=False)

    def start(self, counters: Mapping[str, int]) -> None:
        self.due = next_multiple(counters[self.unit], self.period)

    def run_if_due(self, counters: Mapping[str, int]) -> bool:
        if self.due is None or counters[self.unit] < self.due:
            return False
        self.due = next_multiple(counters[self.unit], self.period)
        return bool(self.action())


def run_due(schedule: Sequence[Every], counters: Mapping[str, int]) -> bool:
    """Every row that is due, in order; True (and the later rows skipped) once one asks to stop."""
    return any(row.run_if_due(counters) for row in schedule)
