"""The value-based family from YAML: each component's math, and every named variant end to end."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict
from torch import nn

from tb3rl.config import NetworkConfig
from tb3rl.errors import ConfigError
from tb3rl.training.factories import TRANSITION_KEYS, make_q_network
from tb3rl.training.job import train_job
from tb3rl.training.nstep import STEPS_KEY, LockstepNStepWindow, NStepWindow

from .helpers import TINY_RUN, compose_run

# the default suite runs the widest combination end to end; each part alone in the slow one
NAMED_VARIANTS = [
    "algo=rainbow",  # every component but the dueling head, in one run
    pytest.param("algo=ddqn_dueling_per", marks=pytest.mark.slow),
    pytest.param("algo=c51", marks=pytest.mark.slow),
    pytest.param("network=noisy", marks=pytest.mark.slow),
    pytest.param("network=dueling", marks=pytest.mark.slow),
    pytest.param("algo.n_step=3", marks=pytest.mark.slow),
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


def _step(t: int, rewards: list[float], done: list[bool], terminated: list[bool]) -> TensorDict:
    """One step of two environments: observation t (env 0) and 100 + t (env 1)."""
    column = lambda values, dtype=torch.float32: torch.tensor(values, dtype=dtype).reshape(2, 1)  # noqa: E731
    following = {
        "observation": column([t + 1.0, 101.0 + t]),
        "reward": column(rewards),
        "done": column(done, torch.bool),
        "terminated": column(terminated, torch.bool),
    }
    return TensorDict(
        {"observation": column([t, 100.0 + t]), "action": torch.tensor([t, t]), "next": TensorDict(following, [2])},
        batch_size=[2],
    )


def test_n_step_transitions_stop_at_a_termination_and_bootstrap_after_a_truncation() -> None:
    window = NStepWindow(3, 0.5, TRANSITION_KEYS)
    # env 0 is cut by the idle timeout at step 3 (truncated: still bootstraps); env 1 terminates at step 1
    steps = [
        _step(0, [1, 10], [False, False], [False, False]),
        _step(1, [2, 20], [False, True], [False, True]),
        _step(2, [3, 5], [False, False], [False, False]),
        _step(3, [4, 6], [True, False], [False, False]),
    ]
    out = [window.push(step) for step in steps]
    assert len(out[0]) == 0  # no window complete yet
    # step 1: env 1's episode ended, both its starts are written, with their true lengths, terminated
    assert out[1]["observation"].flatten().tolist() == [101.0, 100.0]
    assert out[1]["next", "reward"].flatten().tolist() == [20.0, 10.0 + 0.5 * 20.0]
    assert out[1][STEPS_KEY].flatten().tolist() == [1.0, 2.0] and out[1]["next", "terminated"].all()
    # step 2: env 0's first full window; env 1's new episode is one step old, not crossed into the old one
    assert out[2]["observation"].flatten().tolist() == [0.0]
    assert out[2]["next", "reward"].item() == 1.0 + 0.5 * 2.0 + 0.25 * 3.0 and out[2][STEPS_KEY].item() == 3.0
    assert out[2]["next", "observation"].item() == 3.0
    # step 3: env 0 truncated: its three open starts end here, not terminated (the target bootstraps)
    assert sorted(out[3]["observation"].flatten().tolist()) == [1.0, 2.0, 3.0]
    assert sorted(out[3][STEPS_KEY].flatten().tolist()) == [1.0, 2.0, 3.0]
    assert not out[3]["next", "terminated"].any() and out[3]["next", "done"].all()
    expected = [4.0, 3.0 + 0.5 * 4.0, 2.0 + 0.5 * 3.0 + 0.25 * 4.0]
    assert sorted(out[3]["next", "reward"].flatten().tolist()) == sorted(expected)


def test_the_population_s_lockstep_n_step_window_writes_the_same_transitions_one_per_env_a_step() -> None:
    """LockstepNStepWindow: NStepWindow's transitions (the termination and truncation above), each
    n - 1 steps after its start, so that every step writes one row per environment."""
    steps = [
        _step(0, [1, 10], [False, False], [False, False]),
        _step(1, [2, 20], [False, True], [False, True]),
        _step(2, [3, 5], [False, False], [False, False]),
        _step(3, [4, 6], [True, False], [False, False]),
        _step(4, [7, 8], [False, False], [False, False]),
        _step(5, [9, 1], [False, False], [False, False]),
    ]
    reference, lockstep = NStepWindow(3, 0.5, TRANSITION_KEYS), LockstepNStepWindow(3, 0.5, TRANSITION_KEYS)

    def by_start(rows: TensorDict) -> dict[float, tuple]:
        fields = ("observation", ("next", "reward"), STEPS_KEY, ("next", "observation"), ("next", "terminated"))
        return {row["observation"].item(): tuple(row[f].item() for f in fields) for row in rows}

    expected, written = {}, {}
    for t, step in enumerate(steps):
        expected.update(by_start(reference.push(step)))
        rows = lockstep.push(step)
        assert (rows is None) == (t < 2) and (rows is None or rows.batch_size == step.batch_size)
        if rows is not None:
            assert sorted(by_start(rows)) == [t - 2.0, 100.0 + t - 2]  # the starts n - 1 steps ago
            written.update(by_start(rows))
    assert written == {start: expected[start] for start in written} and len(written) == 8


@pytest.mark.parametrize("window", [NStepWindow, LockstepNStepWindow])
def test_n_step_windows_keep_their_own_copy_of_a_collector_s_reused_batch(window: type[NStepWindow]) -> None:
    """The collector writes every step into the same tensors (return_same_td): a window holding views
    would see every older step turn into the latest one."""
    steps = [_step(t, [t, 10.0 * t], [t == 3, False], [False, False]) for t in range(6)]
    fresh, reused = window(3, 0.5, TRANSITION_KEYS), window(3, 0.5, TRANSITION_KEYS)
    buffer = steps[0].clone()
    for step in steps:
        buffer.update_(step)  # in place, as the collector does
        expected, got = fresh.push(step.clone()), reused.push(buffer)
        assert (expected is None) == (got is None)
        if expected is not None:
            assert (expected == got).all()


@pytest.mark.parametrize("terminated", [False, True])
def test_the_td_target_discounts_an_n_step_return_by_gamma_to_the_n(terminated: bool) -> None:
    from omegaconf import OmegaConf
    from torchrl.data import Categorical
    from torchrl.modules import QValueActor

    from tb3rl.config import AlgoConfig
    from tb3rl.training.factories import make_loss

    network = nn.Linear(2, 3)
    with torch.no_grad():
        network.weight.zero_()
        network.bias.copy_(torch.tensor([1.0, 4.0, 2.0]))  # Q(s, .) = (1, 4, 2) everywhere
    actor = QValueActor(network, in_keys=["observation"], spec=Categorical(3))
    algo = OmegaConf.merge(OmegaConf.structured(AlgoConfig), {"name": "dqn", "gamma": 0.9})
    loss = make_loss(algo, actor)
    batch = TensorDict(
        {
            "observation": torch.zeros(1, 2),
            "action": torch.tensor([0]),
            STEPS_KEY: torch.tensor([[3.0]]),
            "next": TensorDict(
                {
                    "observation": torch.zeros(1, 2),
                    "reward": torch.tensor([[2.5]]),
                    "done": torch.tensor([[terminated]]),
                    "terminated": torch.tensor([[terminated]]),
                },
                [1],
            ),
        },
        batch_size=[1],
    )
    target = 2.5 + (0.0 if terminated else 0.9**3 * 4.0)
    assert loss(batch)["loss"].item() == pytest.approx((1.0 - target) ** 2, rel=1e-5)


@pytest.mark.parametrize(
    ("terminated", "steps", "projected"),
    [
        (False, 1.0, [0.0, 0.5, 0.5, 0.0, 0.0]),  # 0.5 + 0.5 * 2 = 1.5: half on atom 1, half on atom 2
        (True, 1.0, [0.5, 0.5, 0.0, 0.0, 0.0]),  # no bootstrap: the reward 0.5 alone
        (False, 2.0, [0.0, 1.0, 0.0, 0.0, 0.0]),  # an n-step row: 0.5 + 0.5^2 * 2 = 1.0
    ],
)
def test_c51_projects_the_target_distribution_onto_the_support(terminated: bool, steps: float, projected) -> None:
    """Support 0..4 (5 atoms), gamma 0.5, reward 0.5, the next state's mass all on atom 2 (value 2):
    the loss is the cross-entropy of the projected target with the predicted distribution."""
    from torchrl.data import Categorical
    from torchrl.modules import DistributionalQValueActor
    from torchrl.objectives import DistributionalDQNLoss

    linear = nn.Linear(1, 10)
    logits = torch.arange(10.0).view(5, 2) * 0.3  # [atoms, actions] in the current state (observation 0)
    with torch.no_grad():
        linear.bias.copy_(logits.flatten())
        linear.weight.zero_()
        linear.weight[4:6, 0] = 100.0  # observation 1 (the next state): atom 2 for both actions
    network = nn.Sequential(linear, nn.Unflatten(-1, (5, 2)))
    actor = DistributionalQValueActor(
        network, in_keys=["observation"], spec=Categorical(2), support=torch.linspace(0, 4, 5)
    )
    loss = DistributionalDQNLoss(actor, gamma=0.5, delay_value=True)
    column = lambda value: torch.tensor([[value], [value]])  # noqa: E731  (two rows: TorchRL's gather needs a batch)
    following = {"observation": torch.ones(2, 1), "reward": column(0.5), "done": column(terminated)}
    batch = TensorDict(
        {
            "observation": torch.zeros(2, 1),
            "action": torch.tensor([1, 0]),
            STEPS_KEY: column(steps),
            "next": TensorDict({**following, "terminated": column(terminated)}, [2]),
        },
        batch_size=[2],
    )
    log_p = logits.log_softmax(0)  # [atoms, actions]
    target = torch.tensor(projected)
    expected = -((target * log_p[:, 1]).sum() + (target * log_p[:, 0]).sum()) / 2
    assert loss(batch)["loss"].item() == pytest.approx(expected.item(), rel=1e-5)


def test_prioritised_replay_samples_by_priority_and_weights_the_loss_as_torchrl_defines() -> None:
    """P(i) = p_i^alpha / sum_j p_j^alpha and weights (P(i) / min_j P(j))^-beta (Schaul et al. 2016);
    TorchRL's DQNLoss writes squared TD errors as the priorities (Schaul: absolute) and reduces the
    weighted loss to sum(w l) / sum(w) (Schaul: mean(w l))."""
    from omegaconf import OmegaConf
    from torchrl.data import Categorical, LazyTensorStorage, TensorDictPrioritizedReplayBuffer
    from torchrl.modules import QValueActor

    from tb3rl.config import AlgoConfig, ReplayBufferConfig
    from tb3rl.training.factories import make_loss

    config = OmegaConf.merge(OmegaConf.structured(ReplayBufferConfig), {"prioritized": True, "capacity": 16})
    buffer = TensorDictPrioritizedReplayBuffer(
        alpha=config.alpha, beta=config.beta, storage=LazyTensorStorage(16), generator=torch.Generator().manual_seed(0)
    )
    buffer.extend(TensorDict({"x": torch.arange(4.0)}, [4]))
    errors = torch.tensor([1.0, 2.0, 4.0, 8.0])
    buffer.update_tensordict_priority(TensorDict({"index": torch.arange(4), "td_error": errors}, [4]))
    batch = buffer.sample(40_000)
    share = (errors**config.alpha) / (errors**config.alpha).sum()
    frequency = torch.bincount(batch["index"], minlength=4) / len(batch)
    assert torch.allclose(frequency, share, atol=0.01)
    weights = (share / share.min()) ** -config.beta
    assert torch.allclose(batch["priority_weight"], weights[batch["index"]], rtol=1e-5)

    network = nn.Linear(2, 3)
    with torch.no_grad():
        network.weight.zero_()
        network.bias.copy_(torch.tensor([1.0, 4.0, 2.0]))  # Q(s, .) = (1, 4, 2)
    loss = make_loss(
        OmegaConf.merge(OmegaConf.structured(AlgoConfig), {"name": "dqn"}),
        QValueActor(network, in_keys=["observation"], spec=Categorical(3)),
    )
    ended = {"observation": torch.zeros(2, 2), "reward": torch.tensor([[3.0], [0.0]])}
    ended |= {"done": torch.ones(2, 1, dtype=torch.bool), "terminated": torch.ones(2, 1, dtype=torch.bool)}
    sample = TensorDict(
        {
            "observation": torch.zeros(2, 2),
            "action": torch.tensor([0, 1]),  # Q 1 against target 3, Q 4 against target 0
            "priority_weight": torch.tensor([1.0, 0.5]),
            "next": TensorDict(ended, [2]),
        },
        batch_size=[2],
    )
    assert loss(sample)["loss"].item() == pytest.approx((1.0 * 2.0**2 + 0.5 * 4.0**2) / 1.5)
    assert sample["td_error"].flatten().tolist() == [4.0, 16.0]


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


def test_rainbow_is_its_parts() -> None:
    combined = compose_run(["algo=rainbow"])
    parts = compose_run(["algo=c51", "algo.n_step=3", "network=noisy", "replay_buffer=prioritized"])
    for group in ("network", "replay_buffer", "exploration", "optim", "env"):
        assert combined[group] == parts[group], group
    assert (combined.algo.name, combined.algo.n_step, combined.algo.loss.distributional) == ("rainbow", 3, True)
    assert combined.algo.support == parts.algo.support and combined.algo.gamma == parts.algo.gamma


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
    train_job(compose_run([*base, "train.frames=600"], run_dir=tmp_path / "a"))
    for artefact in ("results.json", "trajectories.json", "checkpoint.pt", "test_trajectories.png"):
        assert (tmp_path / "a" / artefact).is_file(), artefact
    csv = Path("csv/scalars/train/episode_reward.csv")
    # stopped at 300 frames and continued to 600: the run that never stopped (so it also repeats)
    train_job(compose_run([*base, "train.frames=300"], run_dir=tmp_path / "c"))
    cfg = compose_run(base)
    if cfg.replay_buffer.prioritized:  # the sampler's priorities, which the updates rewrote
        priorities = torch.load(tmp_path / "c" / "checkpoint.pt", weights_only=True)["buffer"]["priorities"]["sum"]
        assert priorities.shape[-1] == 300 - (cfg.algo.n_step - 1) and priorities.std() > 0  # n-step windows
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
        (["algo.n_step=0"], "algo.n_step: 0 is out of range"),
        (["algo=c51", "algo.loss.double_dqn=true"], "algo.loss.double_dqn: TorchRL's DistributionalDQNLoss"),
        (["algo=c51", "network=dueling"], "network.head: 'dueling' with algo.loss.distributional=true"),
        (["algo=c51", "algo.support.v_min=5", "algo.support.v_max=1"], "algo.support: v_min 5.0 must be below"),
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


def test_the_variant_study_is_one_experiment_and_its_population_variants_train_together() -> None:
    from omegaconf import OmegaConf

    from tb3rl.population.trainer import population_key

    study = OmegaConf.load(Path(__file__).resolve().parent.parent / "conf" / "experiment" / "variants.yaml")
    algos = study.hydra.sweeper.params.algo.split(",")
    assert {"dqn", "ddqn", "ddqn_soft", "ddqn_huber", "ddqn_dueling_per", "c51", "rainbow"} == set(algos)
    jobs = {algo: compose_run(["+experiment=variants", f"algo={algo}", "world=second"]) for algo in algos}
    assert all(cfg.train.learner == "stacked" for cfg in jobs.values())  # every named variant stacks
    assert population_key(jobs["dqn"]) == population_key(jobs["ddqn"]) != population_key(jobs["ddqn_dueling_per"])
    assert all(cfg.train.episodes == 5000 and cfg.algo.name == algo for algo, cfg in jobs.items())
