"""What a policy sees of the past: the layout of an observation built from a step's frame and the one before.

A *frame* is one step's 26 numbers (24 ranges, heading, distance). The observation is the frame alone, the
last ``frames`` frames (oldest first, the first frame repeated at an episode's start: TorchRL ``CatFrames``'
layout and padding), or this scan minus the previous one followed by the frame (zero at the start). The
current frame is always the last ``frame_size`` numbers.

Written here, not as TorchRL's ``CatFrames`` transform: the history must be part of the task's saved episode
(exact resume), and the task (torch, batched) and the robot bridge (numpy, one robot) must build it alike.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from tb3rl import robot

MAX_FRAMES = 64


@dataclass(frozen=True)
class History:
    frames: int = 1
    scan_difference: bool = False
    num_beams: int = robot.NUM_BEAMS

    @property
    def frame_size(self) -> int:
        return self.num_beams + 2

    @property
    def size(self) -> int:
        """The observation's length."""
        return self.frame_size * self.frames + (self.num_beams if self.scan_difference else 0)

    @property
    def kind(self) -> str:
        return "scan_difference" if self.scan_difference else "frames"

    def first(self, frame: Any) -> Any:
        """The observation [..., size] at an episode's first step, from its frame [..., frame_size]."""
        if self.scan_difference:
            return _join([frame[..., : self.num_beams] * 0, frame])
        return frame if self.frames == 1 else _join([frame] * self.frames)

    def next(self, previous: Any, frame: Any) -> Any:
        """The observation after ``previous`` (the last step's observation) when this step's frame is ``frame``."""
        if self.scan_difference:
            before = previous[..., -self.frame_size : -self.frame_size + self.num_beams]
            return _join([frame[..., : self.num_beams] - before, frame])
        return frame if self.frames == 1 else _join([previous[..., self.frame_size :], frame])

    def current(self, observation: Any) -> Any:
        """This step's frame [..., frame_size] of an observation."""
        return observation[..., -self.frame_size :]

    def describe(self) -> dict[str, Any]:
        """``policy.json``'s account of the layout, for a runtime that builds the observation itself."""
        if self.scan_difference:
            layout = f"[this scan minus the previous scan ({self.num_beams}), this frame ({self.frame_size})]"
            start = "the difference is zero at an episode's first step"
        else:
            layout = f"{self.frames} frames of {self.frame_size}, the oldest first and this step's last"
            start = "an episode's first frame fills every slot"
        return {"kind": self.kind, "frames": self.frames, "frame_size": self.frame_size, "layout": layout,
                "at_episode_start": start}  # fmt: skip

    @classmethod
    def from_description(cls, described: dict[str, Any], size: int) -> History:
        """From ``policy.json`` (untrusted): a ValueError, naming nothing of it, unless it adds up to ``size``."""
        kind, frames = described["kind"], described["frames"]
        if kind not in ("frames", "scan_difference") or not isinstance(frames, int) or isinstance(frames, bool):
            raise ValueError("history: expected kind 'frames' or 'scan_difference' and a whole number of frames")
        if not 1 <= frames <= MAX_FRAMES or (kind == "scan_difference" and frames != 1):
            raise ValueError(f"history: expected 1 to {MAX_FRAMES} frames, and one with a scan difference")
        history = cls(frames, kind == "scan_difference")
        if history.size != size:
            raise ValueError("history: its layout does not add up to the policy's input size")
        return history


def _join(parts: list[Any]) -> Any:
    """Concatenate on the last axis, numpy arrays or torch tensors alike."""
    if isinstance(parts[0], np.ndarray):
        return np.concatenate(parts, axis=-1)
    import torch  # the caller's tensors are torch's: already imported

    return torch.cat(parts, -1)
