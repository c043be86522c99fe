"""The value-based family from YAML: each component's math, and every named variant end to end."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from torch import nn

from tb3rl.config import NetworkConfig
from tb3rl.errors import ConfigError
from tb3rl.training.factories import make_q_network
from tb3rl.training.job import train_job

from .helpers import TINY_RUN, compose_run

# the named combination covers its parts in the default suite; each part alone in the slow one
NAMED_VARIANTS = [
    "algo=ddqn_dueling_per",
    pytest.param("network=noisy", marks=pytest.mark.slow),
    pytest.param("network=dueling", marks=pytest.mark.slow),
]


def test_the_dueling_head_adds_the_centred_advantage_to_the_value() -> None:
    network = make_q_network(NetworkConfig(hidden_sizes=[4], dropout=0.0, head="dueling"), 3, 5)
    with torch.no_grad():
        network.features[0].weight.copy_(torch.eye(4, 3))  # features: relu of the first three inputs, and 0
        network.features[0].bias.zero_()
        network.advantage[0].weight.copy_(torch.arange(20.0).view(5, 4))
        network.advantage[0].bias.copy_(torch.tensor([1.0, -1.0, 2.0, 0.0, 3.0]))
        network.value[0].weight.copy_(torch.tensor([[1.0, 1.0, 1.0, 1.0]]))
        network.value[0].bias.fill_(0.5)
    x = torch.tensor([[1.0, 2.0, 3.0], [-1.0, 0.5, 0.0]])
    h = torch.relu(torch.cat([x, torch.zeros(2, 1)], 1))
    advantage = h @ torch.arange(20.0).view(5, 4).T + torch.tensor([1.0, -1.0, 2.0, 0.0, 3.0])
    value = h.sum(1, keepdim=True) + 0.5
    q = network(x)
    assert torch.allclose(q, value + advantage - advantage.mean(1, keepdim=True))
    assert torch.allclose(q.mean(1), value.squeeze(1))  # centred: the mean Q is the state value
    assert torch.equal(q.argmax(1), advantage.argmax(1))


def test_noisy_layers_explore_in_training_and_act_on_their_means_in_tests() -> None:
    from torchrl.modules import NoisyLinear, reset_noise

    network = make_q_network(NetworkConfig(hidden_sizes=[8], dropout=0.0, noisy=True), 3, 5)
    assert sum(isinstance(m, NoisyLinear) for m in network.modules()) == 2
    x = torch.rand(4, 3)
    first = network(x)
    network.apply(reset_noise)
    assert not torch.allclose(first, network(x))  # training: weights are mu + sigma * epsilon, new epsilon
    network.eval()
    means = network(x)
    network.apply(reset_noise)
    assert torch.equal(means, network(x))  # eval (the test protocol): the means alone
    assert compose_run(["network=noisy"]).exploration.eps_init == 0.0  # the noise explores, not epsilon


def test_the_named_combination_is_its_parts() -> None:
    combined = compose_run(["algo=ddqn_dueling_per"])
    parts = compose_run(["algo=ddqn", "network=dueling", "replay_buffer=prioritized"])
    assert combined.algo.name == "ddqn_dueling_per" and combined.algo.loss.double_dqn
    for group in ("network", "replay_buffer", "exploration", "optim", "env"):
        assert combined[group] == parts[group], group
    assert combined.network.head == "dueling" and combined.replay_buffer.prioritized


@pytest.mark.parametrize("variant", NAMED_VARIANTS)
def test_a_variant_runs_repeats_and_resumes_exactly(variant: str, tmp_path: Path) -> None:
    base = [*TINY_RUN, variant, "train.checkpoint_every_episodes=0"]
    for name in ("a", "b"):
        train_job(compose_run([*base, "train.frames=600"], run_dir=tmp_path / name))
    for artefact in ("results.json", "trajectories.json", "checkpoint.pt", "test_trajectories.png"):
        assert (tmp_path / "a" / artefact).is_file(), artefact
    csv = Path("csv/scalars/train/episode_reward.csv")
    assert (tmp_path / "a" / csv).read_text() == (tmp_path / "b" / csv).read_text()
    # stopped at 300 frames and continued to 600: the run that never stopped
    train_job(compose_run([*base, "train.frames=300"], run_dir=tmp_path / "c"))
    (tmp_path / "c" / "results.json").unlink()
    train_job(compose_run([*base, "train.frames=600", "resume=true"], run_dir=tmp_path / "c"))
    assert (tmp_path / "c" / csv).read_text() == (tmp_path / "a" / csv).read_text()
    whole, resumed = (json.loads((tmp_path / n / "results.json").read_text()) for n in ("a", "c"))
    assert whole == resumed


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["network=dueling", "network.dropout=0.2"], "network.dropout: 0.2 with network.head=dueling"),
        (["network.head=noisy"], "network.head: unknown 'noisy'"),
        (["replay_buffer=prioritized", "replay_buffer.alpha=1.5"], "replay_buffer.alpha"),
    ],
)
def test_incompatible_or_unknown_parts_are_one_line_at_start(overrides: list[str], message: str, tmp_path) -> None:
    with pytest.raises(ConfigError, match=message.replace(".", r"\.")):
        train_job(compose_run([*TINY_RUN, *overrides], run_dir=tmp_path))
    assert not (tmp_path / "checkpoint.pt").exists()


def test_a_users_own_combination_from_an_outside_folder(tmp_path: Path) -> None:
    (tmp_path / "algo").mkdir()
    (tmp_path / "algo" / "mine.yaml").write_text(
        "# @package _global_\ndefaults:\n  - /algo/dqn@algo\n  - /network/dueling@network\n  - _self_\n"
        "algo:\n  name: mine\n  gamma: 0.95\n"
    )
    cfg = compose_run([f"hydra.searchpath=[file://{tmp_path}]", "algo=mine"])
    assert (cfg.algo.name, cfg.algo.gamma, cfg.network.head, cfg.algo.loss.double_dqn) == (
        "mine",
        0.95,
        "dueling",
        False,
    )
    assert isinstance(make_q_network(cfg.network, 26, 5), nn.Module)
