"""SAC, TD3, DDPG and PPO on continuous commands and discrete SAC through the one trainer: member independence,
exact resume (PPO's mid-rollout too), the greedy actor a checkpoint holds, its export and drive, TD3's delayed
actor, PPO's rollout order and behaviour log-probabilities, and the configs the learner refuses."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.modules import TanhNormal

from tb3rl.bridge.core import Driver, Odom
from tb3rl.bridge.policy import policy_from_checkpoint, policy_from_export
from tb3rl.config import check_run_config
from tb3rl.envs.nav_env import make_env
from tb3rl.errors import ConfigError
from tb3rl.export import export_policy
from tb3rl.population import train_population
from tb3rl.population.loss_learner import LossModuleLearner
from tb3rl.population.on_policy import PPOLearner
from tb3rl.population.replay import StackedReplay
from tb3rl.population.trainer import Population
from tb3rl.training import actor_critic, factories
from tb3rl.training.checkpoint import CheckpointError
from tb3rl.training.evaluate import evaluate_checkpoint, load_actor

from .helpers import TINY_RUN, compose_run, same_run
from .test_bridge_core import lds01

ACTOR_CRITIC_RUN = [
    *TINY_RUN,
    "train.frames=160",
    "env.max_steps=40",
    "train.random_frames=100",
    "replay_buffer.batch_size=32",
]
# PPO takes no random frames; its rollout is 64 frames (two a run and a part), trained 2 epochs of 2 minibatches
ALGO_RUN = {"ppo": ["train.random_frames=0", "replay_buffer.capacity=64", "algo.actor_critic.epochs=2"]}


def _population(root: Path, algo: str, seeds: list[int], extra: list[str] | None = None) -> Path:
    protocol = ["eval.epsilon=0"] if algo == "sac" else []
    own = [f"algo={algo}", *ALGO_RUN.get(algo, []), *protocol, *(extra or [])]
    cfgs = [compose_run([*ACTOR_CRITIC_RUN, f"seed={s}", *own], run_dir=root / f"{algo}_{s}") for s in seeds]
    train_population(cfgs)
    return root


def _killed_after_a_checkpoint_and_resumed(
    root: Path,
    algo: str,
    monkeypatch: pytest.MonkeyPatch,
    extra: list[str] | None = None,
    at_kill: Callable[[dict], None] | None = None,
) -> Path:
    """A population [1, 2] killed right after its first checkpoint round (mid-run), then resumed; ``at_kill``
    sees seed 1's checkpoint as the kill left it."""
    save = Population.save

    def save_then_die(self: Population, members: list) -> None:
        save(self, members)
        raise KeyboardInterrupt

    monkeypatch.setattr(Population, "save", save_then_die)
    with pytest.raises(KeyboardInterrupt):
        _population(root, algo, [1, 2], extra)
    monkeypatch.setattr(Population, "save", save)
    assert not list(root.glob("*/results.json"))
    state = torch.load(root / f"{algo}_1" / "checkpoint.pt", weights_only=True)
    assert state["counters"]["frames"] < 160
    if at_kill is not None:
        at_kill(state)
    return _population(root, algo, [1, 2], [*(extra or []), "resume=true"])


def _beside_is_alone(root: Path, algo: str) -> Path:
    """Seed 2 beside seed 1 and alone: one run, which learned; the mates are different runs."""
    beside, alone = _population(root / "beside", algo, [1, 2]), _population(root / "alone", algo, [2])
    same_run(beside / f"{algo}_2", alone / f"{algo}_2")
    losses = (alone / f"{algo}_2" / "csv" / "scalars" / "loss" / "td.csv").read_text().split()
    assert losses and "nan" not in losses[-1]
    one, two = (torch.load(beside / f"{algo}_{s}" / "checkpoint.pt", weights_only=True)["actor"] for s in (1, 2))
    assert not torch.equal(next(iter(one.values())), next(iter(two.values())))
    return beside


def test_sac_members_are_independent_resume_exactly_and_evaluate_with_their_deterministic_command(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """SAC in a population: seed 2 beside a mate is the run alone; killed after a checkpoint and resumed it is
    the uninterrupted run; its checkpoint's actor gives the squashed Gaussian's deterministic command, and
    ``launch/evaluate.py``'s protocol without random commands replays the trainer's own final one."""
    beside = _beside_is_alone(tmp_path, "sac")
    resumed = _killed_after_a_checkpoint_and_resumed(tmp_path / "killed", "sac", monkeypatch)
    for seed in (1, 2):
        same_run(beside / f"sac_{seed}", resumed / f"sac_{seed}")
    rows = torch.load(beside / "sac_2" / "checkpoint.pt", weights_only=True)["buffer"]["rows"]
    assert rows["action"].dtype == torch.float32 and 0 < rows["action"].abs().max() <= 1.5  # commands

    agent = load_actor(beside / "sac_1" / "checkpoint.pt", torch.device("cpu"))
    observation = torch.randn(7, 26, generator=torch.Generator().manual_seed(0))
    outputs = agent.actor.module[0](observation).detach()
    expected = TanhNormal(outputs[:, :1], outputs[:, 1:].exp(), low=-1.5, high=1.5).deterministic_sample
    with torch.no_grad():
        command = agent.actor(TensorDict({"observation": observation}, [7]))["action"]
    assert torch.allclose(command, expected) and command.shape == (7, 1)
    protocol = ["seed=2", "eval.epsilon=0", "eval.trials_per_goal=2"]
    cfg = compose_run([f"checkpoint={beside}/sac_1/checkpoint.pt", *protocol], config_name="evaluate")
    results = evaluate_checkpoint(cfg, tmp_path / "eval")
    assert results["eval"] == json.loads((beside / "sac_1" / "results.json").read_text())["eval"]
    paths = [json.loads((folder / "trajectories.json").read_text()) for folder in (beside / "sac_1", tmp_path / "eval")]
    assert paths[0] == paths[1]
    _exports_its_command(beside / "sac_1" / "checkpoint.pt", tmp_path / "export", command, observation)


def _exports_its_command(
    checkpoint: Path, folder: Path, command: torch.Tensor, observation: torch.Tensor, format: str = "torchscript"
) -> None:
    """The export gives the checkpoint's command and stops on garbage; policy.json says it is a command;
    the bridge's policy gives that command, and its driver clips it to the range and stops on a NaN."""
    written = export_policy(checkpoint, folder, format)
    meta = json.loads(written["metadata"].read_text())
    assert meta["actions"]["kind"] == "continuous" and meta["actions"]["angular_range_rad_s"] == [-1.5, 1.5]
    assert meta["outputs"] == {"command": [None, 1], "valid": [None]} and meta["invalid_rows"]["command"] == 0.0
    garbage = torch.cat([observation, torch.full((1, 26), float("nan"))])
    if format == "onnx":
        import onnxruntime

        session = onnxruntime.InferenceSession(str(written["policy"]))
        exported, valid = session.run(None, {"observation": garbage.numpy()})
        policy, contract = policy_from_export(folder)
    else:
        exported, valid = (out.numpy() for out in torch.jit.load(str(written["policy"]))(garbage))
        policy, contract = policy_from_checkpoint(checkpoint)
    assert np.allclose(exported[:7], command.numpy(), atol=1e-6) and valid.tolist() == [True] * 7 + [False]
    assert exported[7, 0] == 0.0
    assert contract.angular_range == (-1.5, 1.5) and contract.angular_velocities == ()
    outputs, angular = policy(observation[0].numpy())
    assert angular == pytest.approx(float(command[0, 0]), abs=1e-6) and outputs.shape == (1,)
    assert math.isnan(policy(garbage[7].numpy())[1])
    for angular, expected in ((9.0, 1.5), (-0.25, -0.25), (math.nan, 0.0)):
        driver = Driver(lambda _, a=angular: (np.float32([a]), a), contract)
        driver.set_goal([2.0, 0.0])
        driver.on_odom(Odom(0.0, 0.0, 0.0), 0.0)
        driver.on_scan(lds01([2.0] * 360), 0.0)
        step = driver.step(0.0)
        assert step.angular == expected and (step.reason == "policy") == math.isfinite(angular)


@pytest.mark.slow  # the default suite exports TorchScript and drives from the checkpoint (the same outputs)
def test_an_actor_critic_exports_to_onnx_and_drives_from_the_export(tmp_path: Path) -> None:
    run = _population(tmp_path / "run", "td3", [1])
    agent = load_actor(run / "td3_1" / "checkpoint.pt", torch.device("cpu"))
    observation = torch.rand(7, 26, generator=torch.Generator().manual_seed(0)) * 2.5
    with torch.no_grad():
        command = agent.actor(TensorDict({"observation": observation}, [7]))["action"]
    _exports_its_command(run / "td3_1" / "checkpoint.pt", tmp_path / "export", command, observation, "onnx")


@pytest.mark.parametrize(
    "algo",
    [
        "td3",  # with the test protocol's random commands (SAC's runs evaluate without)
        pytest.param("ddpg", marks=pytest.mark.slow),  # the same learner as TD3's, with DDPGLoss
        "sac_discrete",  # a categorical policy over the paper's actions
    ],
)
def test_td3_ddpg_and_discrete_sac_members_are_independent(algo: str, tmp_path: Path) -> None:
    beside = _beside_is_alone(tmp_path, algo)
    agent = load_actor(beside / f"{algo}_1" / "checkpoint.pt", torch.device("cpu"))
    observation = torch.rand(7, 26, generator=torch.Generator().manual_seed(0)) * 2.5
    with torch.no_grad():
        greedy = agent.actor(TensorDict({"observation": observation}, [7]))
    if algo == "sac_discrete":  # the most probable action, an index as the paper's
        assert torch.equal(greedy["action"], greedy["action_value"].argmax(-1)) and greedy["action"].dtype == torch.long
        meta = json.loads(
            export_policy(beside / f"{algo}_1" / "checkpoint.pt", tmp_path / "x", "torchscript")["metadata"].read_text()
        )
        assert meta["actions"]["kind"] == "discrete" and "logits" in meta["actions"]["q_values_are"]
    else:
        assert greedy["action"].shape == (7, 1) and greedy["action"].abs().max() <= 1.5
        _a_crafted_actor_critic_config_is_refused_unquoted(beside / f"{algo}_1" / "checkpoint.pt", tmp_path)


def _a_crafted_actor_critic_config_is_refused_unquoted(checkpoint: Path, tmp_path: Path) -> None:
    """A checkpoint whose config names an unknown loss, or discrete actions for a command actor, is one line
    that does not quote it."""
    state = torch.load(checkpoint, weights_only=True)
    for part, key, value in (("algo", "actor_critic", {"loss": "evil_loss"}), ("env", "actions", "discrete")):
        crafted = {**state, "config": {**state["config"], part: {**state["config"][part], key: value}}}
        torch.save(crafted, tmp_path / "crafted.pt")
        with pytest.raises(CheckpointError, match="does not fit its own network config") as error:
            load_actor(tmp_path / "crafted.pt", torch.device("cpu"))
        assert "\n" not in str(error.value) and "evil" not in str(error.value)


@pytest.mark.parametrize(
    ("algo", "learner"),
    [
        ("td3", "stacked"),
        pytest.param("ddpg", "stacked", marks=pytest.mark.slow),  # the same learner as TD3's, with DDPG's loss
        pytest.param("td3", "torchrl", marks=pytest.mark.slow),  # SAC's resume tests this learner's keys
        ("sac_discrete", "stacked"),  # its actions are indices; its temperature is carried as SAC's
    ],
)
def test_td3_ddpg_and_discrete_sac_resume_exactly(
    algo: str, learner: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    extra = [f"train.learner={learner}"]
    whole = _population(tmp_path / "whole", algo, [1, 2], extra)
    resumed = _killed_after_a_checkpoint_and_resumed(tmp_path / "killed", algo, monkeypatch, extra)
    for seed in (1, 2):
        same_run(whole / f"{algo}_{seed}", resumed / f"{algo}_{seed}")


def test_td3_moves_its_actor_and_targets_every_second_update_and_its_critics_every_update() -> None:
    env = make_env("first", num_envs=1, actions="continuous")
    cfg = compose_run(["algo=td3"])
    torch.manual_seed(0)
    parts = actor_critic.make_parts(cfg.algo, cfg.network, cfg.optim, env, torch.device("cpu"))
    learner = LossModuleLearner([parts], cfg.network, cfg.optim, cfg.exploration, [torch.Generator()])
    g = torch.Generator().manual_seed(1)
    batch = TensorDict(
        {
            "observation": torch.randn(1, 16, 26, generator=g),
            "action": torch.rand(1, 16, 1, generator=g) * 3 - 1.5,
            ("next", "observation"): torch.randn(1, 16, 26, generator=g),
            ("next", "reward"): torch.randn(1, 16, 1, generator=g),
            ("next", "done"): torch.zeros(1, 16, 1, dtype=torch.bool),
            ("next", "terminated"): torch.zeros(1, 16, 1, dtype=torch.bool),
        },
        [1, 16],
    )
    loss = parts.loss

    def snapshot() -> tuple[torch.Tensor, ...]:
        return tuple(
            next(iter(p.flatten_keys().values())).data.flatten().clone()
            for p in (
                loss.actor_network_params,
                loss.qvalue_network_params,
                loss.target_actor_network_params,
            )
        )

    changes = []
    for _ in range(4):
        before = snapshot()
        learner.update(batch, None)
        changes.append([not torch.equal(a, b) for a, b in zip(before, snapshot(), strict=True)])
    assert changes == [[True, True, True], [False, True, False], [True, True, True], [False, True, False]]


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (
            ["algo=td3", "env.actions=discrete"],
            r"^env\.actions: discrete with algo 'td3' \(td3\); expected continuous or twist$",
        ),
        (
            ["algo=sac_discrete", "env.actions=continuous"],
            r"^env\.actions: continuous with algo 'sac_discrete' \(sac_discrete\); expected discrete$",
        ),
        (["algo=sac", "network.dropout=0.2"], r"^network\.dropout: 0\.2 with algo 'sac' \(sac\); expected 0\.0$"),
        (["algo=ddpg", "replay_buffer=prioritized"], r"^replay_buffer\.prioritized: True with algo 'ddpg'"),
        (["algo=sac", "algo.target_update.kind=hard"], r"^algo\.target_update\.kind: hard with algo 'sac'"),
        (["algo=sac", "algo.actor_critic.loss=a2c"], r"^algo\.actor_critic\.loss: unknown 'a2c' \(expected one of"),
        (["algo=ppo", "train.random_frames=10"], r"^train\.random_frames: 10 with algo 'ppo' \(ppo\); expected 0$"),
        (["algo=ppo", "algo.n_step=3"], r"^algo\.n_step: 3 with algo 'ppo' \(ppo\); expected 1$"),
        (["algo=ppo", "train.learner=stacked"], r"^train\.learner: stacked with algo 'ppo' \(ppo\); expected torchrl$"),
        (
            ["algo=ppo", "replay_buffer.capacity=100"],
            r"^replay_buffer\.capacity: PPO's rollout of 100 frames is not a multiple of the collector batch "
            r"\(1 frames\) and of replay_buffer\.batch_size \(64\); expected a multiple of both$",
        ),
    ],
)
def test_what_the_actor_critic_learner_does_not_train_is_refused_in_one_line(
    overrides: list[str], message: str
) -> None:
    with pytest.raises(ConfigError, match=message) as error:
        check_run_config(compose_run(overrides))
    assert "\n" not in str(error.value)


def test_a_twist_policy_trains_evaluates_exports_and_drives_both_velocities(tmp_path: Path) -> None:
    """env.actions=twist with TD3: the replay holds [linear, angular] commands within their ranges (random
    ones first), the checkpoint's actor gives both, the export says so and the bridge drives both, clipped."""
    run = _population(tmp_path / "run", "td3", [1], ["env.actions=twist"])
    rows = torch.load(run / "td3_1" / "checkpoint.pt", weights_only=True)["buffer"]["rows"]["action"]
    linear, angular = rows[..., 0], rows[..., 1]
    assert 0 <= linear.min() < 0.05 and 0.17 < linear.max() <= 0.22 and angular.abs().max() <= 1.5
    agent = load_actor(run / "td3_1" / "checkpoint.pt", torch.device("cpu"))
    observation = torch.rand(7, 26, generator=torch.Generator().manual_seed(0)) * 2.5
    with torch.no_grad():
        command = agent.actor(TensorDict({"observation": observation}, [7]))["action"]
    assert command.shape == (7, 2) and command[:, 0].min() >= 0 and command[:, 0].max() <= 0.22
    written = export_policy(run / "td3_1" / "checkpoint.pt", tmp_path / "export", "torchscript")
    meta = json.loads(written["metadata"].read_text())
    assert meta["actions"]["kind"] == "twist" and meta["actions"]["linear_range_m_s"] == [0.0, 0.22]
    assert meta["outputs"]["command"] == [None, 2]
    policy, contract = policy_from_checkpoint(run / "td3_1" / "checkpoint.pt")
    assert contract.linear_range == (0.0, 0.22)
    outputs, angular_command = policy(observation[0].numpy())
    assert np.allclose(outputs, command[0].numpy(), atol=1e-6) and angular_command == pytest.approx(
        float(command[0, 1])
    )
    for twist, expected in (([0.1, 0.5], (0.1, 0.5)), ([0.9, -9.0], (0.22, -1.5)), ([-0.3, 0.0], (0.0, 0.0))):
        driver = Driver(lambda _, t=twist: (np.float32(t), t[1]), contract)
        driver.set_goal([2.0, 0.0])
        driver.on_odom(Odom(0.0, 0.0, 0.0), 0.0)
        driver.on_scan(lds01([2.0] * 360), 0.0)
        step = driver.step(0.0)
        assert (step.linear, step.angular) == pytest.approx(expected) and step.reason == "policy"


def test_ppo_members_are_independent_resume_exactly_mid_rollout_and_export_their_mean_command(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """PPO in a population: seed 2 beside a mate is the run alone; killed at a checkpoint that holds part of a
    rollout and resumed, each is the uninterrupted run; 160 frames train two 64-frame rollouts (2 epochs of 2
    minibatches each) and keep the last 32 for the next; the actor's command is tanh of the Gaussian's mean."""
    beside = _beside_is_alone(tmp_path, "ppo")

    def mid_rollout(state: dict) -> None:
        assert 0 < state["buffer"]["size"] < 64

    no_replay = ["train.checkpoint_buffer=false"]  # a rollout is no replay: its checkpoint keeps it anyway
    resumed = _killed_after_a_checkpoint_and_resumed(tmp_path / "killed", "ppo", monkeypatch, no_replay, mid_rollout)
    for seed in (1, 2):
        same_run(beside / f"ppo_{seed}", resumed / f"ppo_{seed}")
    state = torch.load(beside / "ppo_1" / "checkpoint.pt", weights_only=True)
    assert state["counters"]["updates"] == 8 and state["buffer"]["size"] == 32
    assert 0 < state["buffer"]["rows"]["action"].abs().max() <= 1.5
    agent = load_actor(beside / "ppo_1" / "checkpoint.pt", torch.device("cpu"))
    observation = torch.randn(7, 26, generator=torch.Generator().manual_seed(0))
    loc = agent.actor.module[0](observation).detach()
    with torch.no_grad():
        command = agent.actor(TensorDict({"observation": observation}, [7]))["action"]
    assert torch.allclose(command, torch.tanh(loc) * 1.5) and command.shape == (7, 1)
    _exports_its_command(beside / "ppo_1" / "checkpoint.pt", tmp_path / "export", command, observation)


@pytest.mark.parametrize("actions", ["continuous", "discrete"])
def test_ppo_trains_each_rollout_in_time_order_from_its_behaviour_policy(actions: str) -> None:
    """The buffer hands PPO its rollout as the environments lived it, episode ends included; the first
    minibatch's probability ratios are 1 (the log-probabilities of the policy that acted), later ones moved."""
    env = make_env("first", num_envs=3, actions=actions, max_steps=8)  # episodes end inside the rollout
    cfg = compose_run(["algo=ppo", "algo.actor_critic.epochs=2", f"env.actions={actions}"])
    torch.manual_seed(0)
    parts = actor_critic.make_parts(cfg.algo, cfg.network, cfg.optim, env, torch.device("cpu"))
    with torch.no_grad():
        lived = env.rollout(20, parts.acting, break_when_any_done=False).select(*factories.TRANSITION_KEYS)
    assert lived["next", "done"].any()
    replay = StackedReplay(60, 1, torch.device("cpu"))
    for step in range(20):  # as the loop stores a step: [envs, members] rows
        replay.extend(lived[:, step].unsqueeze(1))
    rollout = replay.in_order(3)
    assert rollout.shape == (1, 3, 20)
    for key in factories.TRANSITION_KEYS:
        assert torch.equal(rollout[0][key], lived[key]), key
    learner = PPOLearner([parts], cfg.network, cfg.optim, cfg.exploration, [torch.Generator().manual_seed(1)], 2)
    seen = []
    parts.loss.register_forward_hook(lambda _module, _inputs, output: seen.append(output.detach()))
    losses, steps = learner.learn_rollout(rollout, 20)
    assert steps == 6 and len(seen) == 6 and torch.isfinite(losses).all()
    assert float(seen[0]["max_ratio"]) == pytest.approx(1.0, abs=1e-5)
    assert float(seen[0]["kl_approx"]) == pytest.approx(0.0, abs=1e-6)
    assert float(seen[-1]["max_ratio"]) != pytest.approx(1.0, abs=1e-5)


def test_a_ppo_twist_policy_samples_both_velocities_within_their_ranges(tmp_path: Path) -> None:
    run = _population(tmp_path / "run", "ppo", [1], ["env.actions=twist"])
    rows = torch.load(run / "ppo_1" / "checkpoint.pt", weights_only=True)["buffer"]["rows"]["action"]
    linear, angular = rows[..., 0], rows[..., 1]
    assert linear.min() >= 0 and linear.max() <= 0.22 and linear.std() > 0 and angular.abs().max() <= 1.5


def test_a_ppo_member_left_by_its_mate_goes_on_with_its_rollout_as_it_would_alone(tmp_path: Path) -> None:
    """Episode budgets end at different frames: the member left takes its part-filled rollout into a
    population of its own (in memory) and is the run it is alone."""
    budget = ["train.frames=null", "train.episodes=8"]
    together = _population(tmp_path / "together", "ppo", [1, 2], budget)
    went_on = [
        s for s in (1, 2) if "goes on without its finished mates" in (together / f"ppo_{s}" / "run.log").read_text()
    ]
    assert len(went_on) == 1
    seed = went_on[0]
    frames = [torch.load(together / f"ppo_{s}" / "checkpoint.pt", weights_only=True)["counters"] for s in (1, 2)]
    assert frames[seed - 1]["frames"] // 64 > frames[2 - seed]["frames"] // 64  # it trained a rollout after
    same_run(together / f"ppo_{seed}", _population(tmp_path / "alone", "ppo", [seed], budget) / f"ppo_{seed}")


def test_a_discrete_ppo_policy_samples_the_papers_actions_and_exports_its_most_probable_one(tmp_path: Path) -> None:
    run = _population(tmp_path / "run", "ppo", [1], ["env.actions=discrete"])
    rows = torch.load(run / "ppo_1" / "checkpoint.pt", weights_only=True)["buffer"]["rows"]["action"]
    assert rows.dtype == torch.long and set(rows.unique().tolist()) == set(range(5))
    agent = load_actor(run / "ppo_1" / "checkpoint.pt", torch.device("cpu"))
    with torch.no_grad():
        greedy = agent.actor(TensorDict({"observation": torch.rand(7, 26) * 2.5}, [7]))
    assert torch.equal(greedy["action"], greedy["action_value"].argmax(-1))
    meta = json.loads(
        export_policy(run / "ppo_1" / "checkpoint.pt", tmp_path / "x", "torchscript")["metadata"].read_text()
    )
    assert meta["actions"]["kind"] == "discrete" and meta["actions"]["q_values_are"] == "the policy's logits (ppo)"
