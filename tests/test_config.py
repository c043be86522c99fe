"""Composition: every option of every group builds; typos fail at compose time; variants are YAML."""

from __future__ import annotations

import pytest
import torch
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf
from omegaconf.errors import ConfigKeyError, ValidationError

from tb3rl.cli import composition_error, rewrite_argv
from tb3rl.config import CONF_DIR, ON_POLICY_LOSSES
from tb3rl.envs.config import env_config_from
from tb3rl.envs.nav_env import NavEnv
from tb3rl.population.on_policy import PPOLearner
from tb3rl.training import actor_critic, factories
from tb3rl.worlds import world_from_config

from .helpers import compose_run

GROUPS = {
    group: sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))
    for group in ("algo", "world", "network", "exploration", "thresholds", "logger", "replay_buffer")
}


def build_everything(cfg) -> None:
    """The config's environment and one member's TorchRL modules; a short rollout's loss terms are finite."""
    device = torch.device("cpu")
    env = factories.with_episode_stats(NavEnv(world_from_config(cfg.world), env_config_from(cfg), num_envs=2))
    make = actor_critic.make_parts if cfg.algo.actor_critic.loss else factories.make_q_parts
    parts = make(cfg.algo, cfg.network, cfg.optim, env, device)
    with torch.no_grad():  # as the collector acts
        transitions = env.rollout(3, parts.acting).select(*factories.TRANSITION_KEYS)
    if cfg.algo.actor_critic.loss in ON_POLICY_LOSSES:  # the loss needs the rollout's log-probs and advantages
        learner = PPOLearner([parts], cfg.network, cfg.optim, cfg.exploration, [torch.Generator()], 1)
        assert learner.learn_rollout(transitions[None], transitions.numel())[0].isfinite().all()
        return
    terms = parts.loss(transitions.reshape(-1))
    assert all(value.isfinite() for key, value in terms.items() if key.startswith("loss"))


def test_groups_hold_the_expected_options() -> None:
    assert GROUPS["algo"] == [
        *("c51", "ddpg", "ddqn", "ddqn_dueling_per", "ddqn_huber", "ddqn_soft", "dqn", "ppo", "rainbow"),
        *("sac", "sac_discrete", "td3"),
    ]
    stages = [
        "robotis_stage1",
        "robotis_stage1_ros1",
        "robotis_stage2",
        "robotis_stage2_ros1",
        "robotis_stage3",
        "robotis_stage3_ros1",
        "robotis_stage4",
        "robotis_stage4_ros1",
    ]
    assert GROUPS["world"] == ["file", "first", *stages, "second", "third", "third_lab4m"]
    assert GROUPS["network"] == ["dueling", "mlp3x256", "noisy", "paper"]
    assert GROUPS["exploration"] == ["linear", "multiplicative", "none"]
    assert GROUPS["replay_buffer"] == ["prioritized", "uniform"]
    assert GROUPS["thresholds"] == ["authors_code", "paper", "robotis_ros1", "robotis_ros2"]
    assert GROUPS["logger"] == ["csv", "mlflow", "tensorboard", "wandb"]


@pytest.mark.parametrize(("group", "option"), [(g, o) for g, options in GROUPS.items() for o in options])
def test_every_option_composes_and_instantiates(group: str, option: str) -> None:
    needs = {"world=file": [f"world.path={CONF_DIR / 'world' / 'second.yaml'}"]}  # the file it reads
    build_everything(
        compose_run([f"{group}={option}", *needs.get(f"{group}={option}", []), "replay_buffer.capacity=100"])
    )


def test_defaults_are_the_authors_hyperparameters() -> None:
    assert compose_run([]).algo.name == "ddqn"  # the paper's headline algorithm is the main job
    cfg = compose_run(["algo=dqn"])
    assert cfg.algo.gamma == 0.99 and cfg.algo.loss.loss_function == "l2" and not cfg.algo.loss.double_dqn
    assert cfg.algo.target_update.period == 2000 and cfg.algo.target_update.copy_on_episode_end
    assert cfg.optim.lr == 2.5e-4 and cfg.replay_buffer.batch_size == 64 and cfg.replay_buffer.capacity == 1_000_000
    assert cfg.train.learning_starts == 64 and cfg.train.updates_per_frame == 1.0
    assert (cfg.exploration.eps_init, cfg.exploration.decay, cfg.exploration.eps_end) == (1.0, 0.99, 0.05)
    assert list(cfg.network.hidden_sizes) == [256, 256] and cfg.network.dropout == 0.2
    assert (cfg.env.goal_radius, cfg.env.collision_distance) == (0.25, 0.12)
    authors = compose_run(["thresholds=authors_code"])
    assert (authors.env.goal_radius, authors.env.collision_distance) == (0.35, 0.18)
    ros2 = compose_run(["thresholds=robotis_ros2", "world=robotis_stage4"]).env
    assert (ros2.goal_radius, ros2.collision_distance, ros2.max_steps, ros2.linear_velocity) == (0.2, 0.15, 800, 0.2)
    ros1 = compose_run(["thresholds=robotis_ros1"]).env
    assert (ros1.goal_radius, ros1.collision_distance, ros1.max_steps, ros1.linear_velocity) == (0.2, 0.13, 500, 0.15)


def _leaves(node, prefix=""):
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _leaves(value, f"{prefix}.{key}" if prefix else key)
    else:
        yield prefix, node


def test_ddqn_is_dqn_plus_one_behaviour_key() -> None:
    dqn = dict(_leaves(OmegaConf.to_container(compose_run(["algo=dqn"]).algo)))
    ddqn = dict(_leaves(OmegaConf.to_container(compose_run(["algo=ddqn"]).algo)))
    changed = {k for k in dqn if dqn[k] != ddqn[k]}
    assert changed == {"name", "loss.double_dqn"}


def test_yaml_only_variants_change_what_they_say() -> None:
    soft = compose_run(["algo=ddqn_soft"])
    assert soft.algo.loss.double_dqn and soft.algo.target_update.kind == "soft"
    huber = compose_run(["algo=ddqn_huber"])
    assert huber.algo.loss.double_dqn and huber.algo.loss.loss_function == "smooth_l1"
    from torchrl.objectives import SoftUpdate

    env = NavEnv(world_from_config(soft.world))
    loss = factories.make_loss(soft.algo, factories.make_actor(soft.network, env, torch.device("cpu")))
    assert isinstance(factories.make_target_updater(soft.algo, loss), SoftUpdate)


@pytest.mark.parametrize(
    ("override", "error"),
    [
        ("algo.gama=0.9", ConfigCompositionException),
        ("train.episodes=many", ConfigCompositionException),
        ("world=fourth", ConfigCompositionException),
        ("netwrk=paper", ConfigCompositionException),
    ],
)
def test_schema_rejects_typos_at_compose_time(override: str, error: type) -> None:
    with pytest.raises((error, ConfigKeyError, ValidationError)):
        compose_run([override])


def test_composition_error_is_one_line_naming_the_key() -> None:
    message = composition_error(str(CONF_DIR), "config", ["algo.gama=0.9"])
    assert message is not None and "gama" in message and "\n" not in message
    assert "robotis_stage4_ros1 second third third_lab4m" in composition_error(
        str(CONF_DIR), "config", ["world=fourth"]
    )
    assert composition_error(str(CONF_DIR), "config", ["algo=ddqn", "seed=range(1,6)", "--multirun"]) is None


def test_a_sweepers_search_space_is_left_to_the_sweeper() -> None:
    """interval(...) cannot be enumerated: the pre-check skips it (Optuna samples it; Hydra checks the
    key when it composes each trial) and still checks everything else on the command line."""
    interval = ["--multirun", "hydra/sweeper=optuna", "optim.lr=interval(1e-4,1e-3)"]
    assert composition_error(str(CONF_DIR), "config", [*interval, "train.episodes=3"]) is None
    message = composition_error(str(CONF_DIR), "config", [*interval, "train.episodes=0"])
    assert message == "train.episodes: 0 is out of range; expected a number in [1, inf)"


def test_rewrite_argv_ranges_and_multirun() -> None:
    assert rewrite_argv(["algo=ddqn", "world=third", "seed=1..5", "multirun"]) == [
        "--multirun",
        "algo=ddqn",
        "world=third",
        "seed=range(1,6)",
    ]
    assert rewrite_argv(["multirun", "seed=0..1", "train.frames=10"])[0] == "--multirun"
    assert rewrite_argv(["seed=1,2", "train.lr=1e-3"]) == ["seed=1,2", "train.lr=1e-3"]
    with pytest.raises(SystemExit, match="empty"):
        rewrite_argv(["seed=5..1"])


@pytest.mark.parametrize(
    ("world", "episodes"), [("first", 3000), ("second", 5000), ("third", 5000), ("third_lab4m", 5000)]
)
def test_paper_experiments_carry_each_worlds_budget(world: str, episodes: int) -> None:
    from tb3rl.training.lifecycle import scaled_budget

    full = compose_run(["+experiment=paper", f"world={world}"])
    assert full.train.episodes == episodes and scaled_budget(full) == (episodes, None)
    short = compose_run(["+experiment=paper_short", f"world={world}"])
    assert scaled_budget(short) == (episodes // 10, None)
    assert full.algo.name == "dqn" and not full.train.progress


def test_worlds_from_a_search_path_compose(tmp_path) -> None:
    (tmp_path / "world").mkdir()
    text = (CONF_DIR / "world" / "second.yaml").read_text().replace("name: second", "name: mine")
    (tmp_path / "world" / "mine.yaml").write_text(text)
    search = f"hydra.searchpath=[file://{tmp_path}]"
    assert composition_error(str(CONF_DIR), "config", [search, "world=mine"]) is None
    assert "Could not find 'world/mine'" in composition_error(str(CONF_DIR), "config", ["world=mine"])


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("optim.max_grad_norm=-1", "optim.max_grad_norm"),
        ("replay_buffer.batch_size=0", "replay_buffer.batch_size"),
        ("replay_buffer.capacity=10", "replay_buffer.capacity"),
        ("algo.gamma=1.5", "algo.gamma"),
        ("optim.lr=0", "optim.lr"),
        ("optim.lr=-0.01", "optim.lr"),
        ("eval.epsilon=-1", "eval.epsilon"),
        ("exploration.decay=2", "exploration.decay"),
        ("exploration.eps_init=5", "exploration.eps_init"),
        ("train.checkpoint_every_episodes=-1", "train.checkpoint_every_episodes"),
        ("network.dropout=1.5", "network.dropout"),
        ("train.torch_threads=-1", "train.torch_threads"),
        ("replay_buffer.alpha=-1", "replay_buffer.alpha"),
        ("eval.trials_per_goal=0", "eval.trials_per_goal"),
        ("env.goal_radius=nan", "env.goal_radius"),
        ("env.max_steps=0", "env.max_steps"),
        ("network.hidden_sizes=[256,0]", "network.hidden_sizes"),
        ("train.updates_per_frame=0", "train.updates_per_frame"),
        ("seed=-3", "seed"),
    ],
)
def test_a_value_out_of_its_schema_range_is_one_line_at_compose_time(override: str, key: str) -> None:
    message = composition_error(str(CONF_DIR), "config", [override])
    assert message is not None and message.startswith(f"{key}:") and "\n" not in message, message


def test_every_numeric_schema_field_has_a_range() -> None:
    import dataclasses

    from tb3rl.config import RunConfig
    from tb3rl.envs.config import EnvConfig

    def numeric_fields(schema: type, prefix: str = "") -> list[tuple[str, dataclasses.Field]]:
        found = []
        for item in dataclasses.fields(schema):
            factory = item.default_factory
            if isinstance(factory, type) and dataclasses.is_dataclass(factory):
                found += numeric_fields(factory, f"{prefix}{item.name}.")
            elif any(word in str(item.type) for word in ("int", "float")):
                found.append((f"{prefix}{item.name}", item))
        return found

    fields = numeric_fields(RunConfig) + numeric_fields(EnvConfig, "env.")
    assert len(fields) > 40
    missing = [name for name, item in fields if "range" not in item.metadata]
    assert not missing, missing
