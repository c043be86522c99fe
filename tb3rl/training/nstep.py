"""n-step transitions from one-step ones, episode by episode (Sutton 1988; Rainbow's multi-step).

Why not TorchRL's ``MultiStepTransform``: it needs an ``[envs, T]`` storage and does not shift
``("next", "terminated")`` when an episode ends inside the window (torchrl-notes.md); this keeps
the replay's flat storage and writes each transition once its window is complete.

A transition starting at step ``s`` covers ``m = min(n, steps to its episode's end)`` steps:
reward ``sum_k gamma^k r_{s+k}``, the observation, done and terminated flags after step
``s + m - 1``, and ``steps_to_next_obs = m``, which TorchRL's TD(0) estimator turns into the
bootstrap discount ``gamma^m``. A truncation (idle timeout) still bootstraps, a termination does not.
"""

from __future__ import annotations

from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase

STEPS_KEY = "steps_to_next_obs"  # what torchrl.objectives.value.TD0Estimator reads


class NStepWindow:
    """The last ``n`` steps of every environment; ``push`` returns the transitions it completes."""

    def __init__(self, n: int, gamma: float, keys: tuple[Any, ...]) -> None:
        self.n, self.gamma, self.keys = n, gamma, keys
        self.steps: list[TensorDictBase] = []  # up to n one-step batches [E], oldest first
        self.age: torch.Tensor | None = None  # [E] steps of each env's current episode in the window

    def push(self, step: TensorDictBase) -> TensorDictBase:
        """Add one step [E] of every environment; the completed n-step transitions [rows]."""
        step = self._remember(step)
        if self.age is None:
            self.age = torch.zeros(step.batch_size[0], dtype=torch.long, device=step.device)
        self.age = (self.age + 1).clamp_max(self.n)
        done = step["next", "done"].reshape(-1)
        depth = len(self.steps)
        lags = torch.arange(depth, device=step.device)[:, None]  # lag k: the transition started k steps ago
        # a start exists within its episode (k < age); it is complete when the window is full or the episode ended
        ready = (lags < self.age) & (done | (lags == self.n - 1))
        lag, env = ready.nonzero(as_tuple=True)
        rewards = torch.stack([s["next", "reward"].reshape(-1) for s in self.steps])  # [depth, E]
        discounts = self.gamma ** torch.arange(depth, dtype=rewards.dtype, device=step.device)
        # the return of the start at lag k: rewards of steps depth-1-k .. depth-1, discounted from the first
        returns = torch.stack([(rewards[depth - 1 - k :] * discounts[: k + 1, None]).sum(0) for k in range(depth)])
        starts = torch.stack([s.select("observation", "action") for s in self.steps])[depth - 1 - lag, env]
        out = step[env].clone()
        out.update(starts)
        out.set(("next", "reward"), returns[lag, env].reshape(out["next", "reward"].shape))
        out.set(STEPS_KEY, (lag + 1).to(rewards.dtype).reshape(-1, 1))
        self.age = torch.where(done, torch.zeros_like(self.age), self.age)
        return out

    def _remember(self, step: TensorDictBase) -> TensorDictBase:
        """A copy of ``step``'s transition keys into the window: the collector writes its next step
        into the same tensors (``return_same_td``), which would turn every view kept into the latest step."""
        step = step.select(*self.keys).clone()
        self.steps = [*self.steps, step][-self.n :]
        return step

    def state_dict(self) -> dict[str, Any]:
        """Plain tensors (checkpoints load with weights_only=True, which refuses TensorDicts)."""
        return {"steps": [s.cpu().to_dict() for s in self.steps], "age": self.age}

    def load_state_dict(self, state: dict[str, Any], device: torch.device) -> None:
        self.steps = [TensorDict(s, batch_size=[len(s["action"])]).to(device) for s in state["steps"]]
        self.age = None if state["age"] is None else state["age"].to(device)


class LockstepNStepWindow(NStepWindow):
    """NStepWindow's transitions, each written ``n - 1`` steps after its start even when its episode
    ended sooner: one transition per environment a step, so that a population's members, whose
    episodes end at different steps, still write their replay rows in lockstep (tb3rl.population).

    ``push`` takes and returns one step of any batch shape ([P, E] in a population); None until the
    window holds ``n`` steps.
    """

    def push(self, step: TensorDictBase) -> TensorDictBase | None:  # type: ignore[override]
        step = self._remember(step)
        if len(self.steps) < self.n:
            return None
        window = torch.stack(self.steps).reshape(self.n, -1)  # [n, rows]: the oldest step is the start
        done, reward = window["next", "done"].reshape(self.n, -1), window["next", "reward"].reshape(self.n, -1)
        # step k of the window belongs to the start's episode while no episode ended at steps 0 .. k-1
        inside = torch.cat((torch.ones_like(done[:1]), (~done[:-1]).long().cumprod(0).bool()))
        lengths = inside.sum(0)  # [rows]: m, at most n
        discounts = self.gamma ** torch.arange(self.n, dtype=reward.dtype, device=reward.device)
        returns = (reward * discounts[:, None] * inside).sum(0)
        out = window[lengths - 1, torch.arange(window.shape[1], device=reward.device)]  # each start's last step
        out.update(window[0].select("observation", "action"))
        out.set(("next", "reward"), returns.reshape(out["next", "reward"].shape))
        out.set(STEPS_KEY, lengths.to(reward.dtype).reshape(-1, 1))
        return out.reshape(step.batch_size)

    def member_state(self, member: int) -> list[dict[str, Any]]:
        """Member ``member``'s rows of the window ([P, E] steps), for its own checkpoint."""
        return [s[member].cpu().to_dict() for s in self.steps]

    def load_members(self, states: list[list[dict[str, Any]]], device: torch.device) -> None:
        """The members' windows side by side (members at equal progress hold equally many steps)."""
        self.steps = [
            torch.stack([TensorDict(state[t], batch_size=[len(state[t]["action"])]) for state in states]).to(device)
            for t in range(len(states[0]))
        ]
