"""DQN and Double DQN targets from torchrl's DQNLoss, checked against hand-computed values."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torch import nn
from torchrl.data import Categorical
from torchrl.modules import QValueActor

from tb3rl.config import AlgoConfig, LossConfig
from tb3rl.training.factories import make_loss

GAMMA = 0.9


class TableQ(nn.Module):
    """Q(s) read from a table: the observation is a one-hot state index."""

    def __init__(self, table: torch.Tensor) -> None:
        super().__init__()
        self.table = nn.Parameter(table.clone())

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return observation @ self.table


def one_hot(i: int) -> torch.Tensor:
    return torch.eye(3)[i]


def build(double: bool, online: torch.Tensor, target: torch.Tensor):
    actor = QValueActor(TableQ(online), in_keys=["observation"], spec=Categorical(2))
    loss = make_loss(AlgoConfig(name="x", gamma=GAMMA, loss=LossConfig(double_dqn=double)), actor)
    # put the hand-chosen target table into the target network
    for value in loss.target_value_network_params.values(True, True):
        value.data.copy_(target)
    return loss


def batch(terminated: bool) -> TensorDict:
    return TensorDict(
        {
            "observation": one_hot(0)[None],
            "action": torch.tensor([1]),
            "next": {
                "observation": one_hot(1)[None],
                "reward": torch.tensor([[1.0]]),
                "done": torch.tensor([[terminated]]),
                "terminated": torch.tensor([[terminated]]),
            },
        },
        [1],
    )


# state 1 is the next state: the online net prefers action 0 there, the target net action 1
ONLINE = torch.tensor([[0.0, 2.0], [5.0, 1.0], [0.0, 0.0]])
TARGET = torch.tensor([[0.0, 0.0], [3.0, 4.0], [0.0, 0.0]])


@pytest.mark.parametrize(
    ("double", "expected_target"),
    [
        (False, 1.0 + GAMMA * 4.0),  # DQN: max_a' Q_target(s', a') = 4
        (True, 1.0 + GAMMA * 3.0),
    ],  # DDQN: Q_target(s', argmax_a' Q_online(s', a') = 0) = 3
)
def test_targets_match_hand_computation(double: bool, expected_target: float) -> None:
    loss = build(double, ONLINE, TARGET)
    data = batch(terminated=False)
    value = loss(data)["loss"].item()
    q_taken = ONLINE[0, 1].item()  # Q_online(s, a=1) = 2
    assert value == pytest.approx((expected_target - q_taken) ** 2)  # l2 loss on one sample


def test_dqn_and_ddqn_differ_exactly_where_the_argmax_disagrees() -> None:
    dqn = build(False, ONLINE, TARGET)(batch(False))["loss"].item()
    ddqn = build(True, ONLINE, TARGET)(batch(False))["loss"].item()
    assert dqn != ddqn
    agree = TARGET.clone()
    agree[1] = torch.tensor([4.0, 3.0])  # now both nets pick action 0 at s'
    assert build(False, ONLINE, agree)(batch(False))["loss"].item() == pytest.approx(
        build(True, ONLINE, agree)(batch(False))["loss"].item()
    )


@pytest.mark.parametrize("double", [False, True])
def test_terminal_transitions_do_not_bootstrap(double: bool) -> None:
    value = build(double, ONLINE, TARGET)(batch(terminated=True))["loss"].item()
    assert value == pytest.approx((1.0 - 2.0) ** 2)


def test_idle_timeouts_still_bootstrap() -> None:
    """The paper's 500-step idle end is a truncation: the target keeps gamma * Q(s')."""
    data = batch(terminated=False)
    data["next", "done"] = torch.tensor([[True]])
    value = build(False, ONLINE, TARGET)(data)["loss"].item()
    assert value == pytest.approx((1.0 + GAMMA * 4.0 - 2.0) ** 2)
