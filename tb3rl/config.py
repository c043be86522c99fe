"""Structured config schemas: Hydra rejects unknown keys and wrong types at compose time.

Defaults are the authors' hyperparameters (paper-facts section 2) unless a comment says otherwise.
Call :func:`register_configs` once before composing (the launchers and tests do).
"""

from __future__ import annotations

import importlib.util
import re
from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from tb3rl.envs.config import EnvConfig, env_config_from
from tb3rl.errors import ConfigError
from tb3rl.ranges import MAX_SEED, bounded, check_ranges
from tb3rl.resources import conf_dir

CONF_DIR = conf_dir()
"""The Hydra config tree; the package is installed in editable mode, so it sits beside it."""


@dataclass
class NetworkConfig:
    """An MLP Q-network; input and output sizes come from the environment's specs."""

    hidden_sizes: list[int] = bounded([256, 256], 1, 1 << 16)
    activation: str = "relu"  # a torch.nn class name, case-insensitive: relu, tanh, elu, ...
    dropout: float = bounded(0.2, 0.0, 1.0, high_open=True)  # before the output layer (authors' code); 0: none
    head: str = "q"  # q: one linear Q layer; dueling: value + centred advantage (TorchRL's DuelingMlpDQNet)
    noisy: bool = False  # TorchRL's NoisyLinear for every layer (Fortunato et al. 2018): exploration by learned noise


@dataclass
class LossConfig:
    """Arguments of torchrl.objectives.DQNLoss."""

    loss_function: str = "l2"  # authors: MSE; "smooth_l1" is the Huber loss
    double_dqn: bool = False  # DDQN: the online net picks argmax a', the target net evaluates it
    delay_value: bool = True  # keep a target network
    distributional: bool = False  # C51 (Bellemare et al. 2017): TorchRL's DistributionalDQNLoss over algo.support


@dataclass
class SupportConfig:
    """The fixed atoms of a distributional Q-network; the default spans this task's returns
    (collision -20, goal +200, paper-facts.md section 1)."""

    atoms: int = bounded(51, 2, 1001)  # C51's 51
    v_min: float = bounded(-20.0, -1e6, 1e6)
    v_max: float = bounded(200.0, -1e6, 1e6)


@dataclass
class TargetUpdateConfig:
    """How the target network follows the online one (torchrl HardUpdate or SoftUpdate)."""

    kind: str = "hard"  # "hard" copies every `period` gradient steps; "soft" is Polyak averaging
    period: int = bounded(2000, 1)  # authors: hard copy every 2000 steps
    tau: float = bounded(0.005, 0.0, 1.0, low_open=True)  # soft-update rate (only for kind=soft)
    copy_on_episode_end: bool = True  # authors' code also copies at every episode end


@dataclass
class ActorCriticConfig:
    """TorchRL's actor-critic losses (tb3rl.training.actor_critic); the values are set by each algorithm's YAML
    (conf/algo/sac.yaml, td3.yaml, ddpg.yaml, sac_discrete.yaml, ppo.yaml), from its paper."""

    # sac (SACLoss), td3 (TD3Loss), ddpg (DDPGLoss), ppo (ClipPPOLoss) on continuous commands, sac_discrete
    # (DiscreteSACLoss) on the discrete actions; None: a Q-learning algorithm
    loss: str | None = None
    alpha_init: float = bounded(1.0, 0.0, 1e6, low_open=True)  # SAC's initial entropy temperature
    # discrete SAC's target entropy as a fraction of the uniform policy's (TorchRL's DiscreteSACLoss)
    target_entropy_weight: float = bounded(0.98, 0.0, 1.0)
    num_qvalue_nets: int = bounded(2, 1, 16)  # SAC and TD3's critics, the minimum of which is the target
    # TD3's target smoothing and TD3/DDPG's Gaussian acting noise, as fractions of each command's half-range
    policy_noise: float = bounded(0.2, 0.0, 10.0)
    noise_clip: float = bounded(0.5, 0.0, 10.0)
    exploration_noise: float = bounded(0.1, 0.0, 10.0)
    policy_delay: int = bounded(1, 1, 1000)  # TD3: the actor and the targets move every policy_delay updates
    # PPO (TorchRL's sota ppo/config_mujoco.yaml): each rollout of replay_buffer.capacity frames a member trains
    # `epochs` passes of minibatches of replay_buffer.batch_size, then is emptied
    epochs: int = bounded(10, 1, 1000)
    clip_epsilon: float = bounded(0.2, 0.0, 1.0, low_open=True)  # the probability ratio's clip
    gae_lambda: float = bounded(0.95, 0.0, 1.0)  # GAE's lambda (Schulman et al. 2016)
    critic_coef: float = bounded(0.25, 0.0, 1e6)  # the value loss's weight in the sum
    entropy_coef: float = bounded(0.0, 0.0, 1e6)  # the entropy bonus's weight; 0: none


@dataclass
class AlgoConfig:
    name: str = MISSING
    gamma: float = bounded(0.99, 0.0, 1.0)
    n_step: int = bounded(1, 1, 100)  # returns over n steps (tb3rl/training/nstep.py); 1: the authors' one-step TD
    loss: LossConfig = field(default_factory=LossConfig)
    support: SupportConfig = field(default_factory=SupportConfig)  # loss.distributional only
    target_update: TargetUpdateConfig = field(default_factory=TargetUpdateConfig)
    actor_critic: ActorCriticConfig = field(default_factory=ActorCriticConfig)


@dataclass
class ExplorationConfig:
    """Epsilon-greedy exploration during training."""

    schedule: str = "multiplicative"  # authors: eps *= decay at every learning step; or "linear"
    eps_init: float = bounded(1.0, 0.0, 1.0)
    eps_end: float = bounded(0.05, 0.0, 1.0)
    decay: float = bounded(0.99, 0.0, 1.0, low_open=True)  # multiplicative schedule
    annealing_steps: int = bounded(10_000, 1)  # linear schedule: learning steps from eps_init to eps_end


@dataclass
class ReplayBufferConfig:
    capacity: int = bounded(1_000_000, 1)  # at least batch_size (checked with it)
    batch_size: int = bounded(64, 1)
    prioritized: bool = False
    alpha: float = bounded(0.6, 0.0, 1.0)  # prioritized replay only
    beta: float = bounded(0.4, 0.0, 1.0)


@dataclass
class OptimConfig:
    lr: float = bounded(2.5e-4, 0.0, 1.0, low_open=True)  # Adam, authors' learning rate
    eps: float = bounded(1e-8, 0.0, 1.0, low_open=True)  # Adam's denominator term (torch's default)
    weight_decay: float = bounded(0.0, 0.0, 1.0)  # Adam's L2 term added to the gradient (not AdamW's)
    fused: bool = True  # torch's fused Adam kernel (CPU and CUDA): faster per step (benchmarks/update_step.py)
    max_grad_norm: float | None = bounded(None, 0.0, low_open=True)  # the authors do not clip


@dataclass
class TrainConfig:
    """Training budget and loop settings; the budget is episodes or frames, whichever ends first."""

    episodes: int | None = bounded(300, 1)  # quick start; the paper: 3000 first world, 5000 others
    frames: int | None = bounded(None, 1)  # environment steps over all environments
    budget_scale: float = bounded(1.0, 0.0, low_open=True)  # multiplies both budgets (0.1: a tenth)
    num_envs: int = bounded(1, 1)  # environments stepped together; each env step is one transition
    frames_per_batch: int | None = bounded(None, 1)  # per collector batch, whole steps of every env; default one
    learning_starts: int = bounded(64, 0)  # transitions in the buffer before the first update (authors)
    # uniformly random actions in the collector batches that start before a member's random_frames frames
    # (TorchRL's init_random_frames; the actor-critic YAMLs set it)
    random_frames: int = bounded(0, 0)
    updates_per_frame: float = bounded(1.0, 0.0, 1024.0, low_open=True)  # gradient steps per transition (authors: 1)
    checkpoint_every_episodes: int = bounded(100, 0)  # 0: only at the end
    # false: checkpoints without the replay buffer (a few MB instead of hundreds, to share or evaluate);
    # a resume then starts from an empty buffer, which is not an exact continuation
    checkpoint_buffer: bool = True
    eval_every_episodes: int | None = bounded(None, 1)  # also run the test protocol every K episodes
    stop_at_success_rate: float | None = bounded(None, 0.0, 1.0)  # stop once a periodic eval reaches this SR
    log_every_frames: int = bounded(1000, 1)
    progress: bool = True  # tqdm progress bar
    torch_threads: int | None = bounded(1, 1, 1024)  # intra-op threads; 1 is fastest for batch-64 updates
    # how the members update (tb3rl.population.learner): stacked, all members in one update; torchrl,
    # each member its own TorchRL loss module (for algorithms without a stacked update)
    learner: str = "stacked"
    # a run's agent starts from this run's final checkpoint (networks, targets, optimiser, epsilon, random
    # stream; tb3rl.training.curriculum sets it per stage); a resume of the run's own checkpoint wins
    start_from: str | None = None


@dataclass
class EvalConfig:
    """The paper's test protocol: trials_per_goal trials of each of the world's test goals."""

    trials_per_goal: int = bounded(25, 1)
    epsilon: float = bounded(0.1, 0.0, 1.0)  # authors test with 10 % random actions; 0 is greedy
    save_trajectories: bool = True


@dataclass
class LoggerConfig:
    """The ``logger`` group (conf/logger/): CSV files always, plus TensorBoard, MLflow or W&B."""

    backend: str = MISSING  # csv | tensorboard | mlflow | wandb (tb3rl/training/loggers.py)
    options: dict[str, Any] = field(default_factory=dict)  # that TorchRL logger's keyword arguments


@dataclass
class CurriculumConfig:
    """Worlds one agent trains on in turn (tb3rl.training.curriculum); no worlds: no curriculum."""

    worlds: list[str] = field(default_factory=list)  # built-in world names or world files, in order
    episodes: list[int] | None = bounded(None, 1)  # each stage's train.episodes; None: train.episodes for all
    # each stage's train.frames (without episodes: frames alone), which ends every member's stage at one
    # update count, so a population stays one stacked population through the stages
    frames: list[int] | None = bounded(None, 1)
    carry_replay: bool = False  # a stage starts with the last stage's replay rows, not an empty buffer


@dataclass
class RunConfig:
    algo: AlgoConfig = field(default_factory=AlgoConfig)
    world: Any = MISSING  # validated by tb3rl.worlds.parse_world, which names the bad entry
    network: NetworkConfig = field(default_factory=NetworkConfig)
    exploration: ExplorationConfig = field(default_factory=ExplorationConfig)
    replay_buffer: ReplayBufferConfig = field(default_factory=ReplayBufferConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)
    seed: int = bounded(0, 0, MAX_SEED)
    device: str = "auto"  # auto | cpu | cuda | cuda:N
    resume: bool = False  # continue from <run dir>/checkpoint.pt
    run_dir: str | None = None  # where artefacts go; None uses Hydra's output directory


@dataclass
class EvaluateConfig:
    """``launch/evaluate.py``: the test protocol on a saved agent, without training."""

    checkpoint: str | None = None  # path to a run's checkpoint.pt (or runs=)
    runs: str | None = None  # a sweep (or run) folder: every training run under it, into <run>/evaluations/<label>/
    label: str = "protocol"  # the evaluation's name under runs= (e.g. greedy, large); finished ones are skipped
    world: Any = None  # from the world group (world=third); None: the world it was trained in
    eval: EvalConfig = field(default_factory=EvalConfig)
    seed: int = bounded(0, 0, MAX_SEED)
    device: str = "auto"
    out_dir: str | None = None  # None uses Hydra's output directory
    video: bool = False  # also animate test trials as GIFs in <out_dir>/video/ (Pillow)
    video_trials: int = bounded(4, 1, 100)  # how many: each goal's first trial, then each goal's second, ...


@dataclass
class ExportConfig:
    """``launch/export.py`` / ``tb3rl-export``: a checkpoint's greedy policy as TorchScript or ONNX."""

    checkpoint: str = MISSING  # path to a run's checkpoint.pt
    format: str = "torchscript"  # torchscript | onnx (the export extra)
    out_dir: str | None = None  # None uses Hydra's output directory


LEARNERS = ("stacked", "torchrl")  # train.learner: tb3rl.population.learner
DEVICE = re.compile(r"auto|cpu|cuda(:\d+)?")  # whether CUDA is there is checked where the job runs
NETWORK_HEADS = ("q", "dueling")
LOGGER_BACKENDS = {"csv": None, "tensorboard": "tensorboard", "mlflow": "mlflow", "wandb": "wandb"}  # -> package


def check_network(cfg: Any) -> None:
    """A known head, and no dropout where the head has no place for it."""
    if cfg.head not in NETWORK_HEADS:
        raise ConfigError(f"network.head: unknown '{cfg.head}' (expected one of {list(NETWORK_HEADS)})")
    if cfg.head == "dueling" and cfg.dropout > 0:
        raise ConfigError(
            f"network.dropout: {cfg.dropout} with network.head=dueling, whose TorchRL module has no dropout; "
            "expected 0 (network=dueling sets it)"
        )


def check_distributional(algo: Any, network: Any) -> None:
    """What TorchRL's DistributionalDQNLoss and a C51 network can do, checked before anything runs."""
    if not algo.loss.distributional:
        return
    if algo.support.v_min >= algo.support.v_max:
        raise ConfigError(f"algo.support: v_min {algo.support.v_min} must be below v_max {algo.support.v_max}")
    if algo.loss.double_dqn:
        raise ConfigError(
            "algo.loss.double_dqn: TorchRL's DistributionalDQNLoss is always double (the online network picks "
            "the next action, the target scores it); the flag does not apply, expected false"
        )
    if network.head != "q":
        raise ConfigError(
            f"network.head: '{network.head}' with algo.loss.distributional=true; the distributional network "
            "has the plain head (expected q)"
        )


ACTOR_CRITIC_LOSSES = ("sac", "td3", "ddpg", "sac_discrete", "ppo")
ON_POLICY_LOSSES = ("ppo",)  # trained on each rollout once, then emptied: tb3rl.population.on_policy
# train.learner=stacked: tb3rl.population.stacked_actor_critic
STACKED_ACTOR_CRITICS = ("sac", "td3", "ddpg", "sac_discrete")


def check_actor_critic(cfg: Any) -> None:
    """An actor-critic loss with the actions it takes (continuous commands; discrete ones for sac_discrete;
    either for ppo) and only what that learner trains: one line each."""
    loss, continuous = cfg.algo.actor_critic.loss, env_config_from(cfg).continuous  # its own checks first
    if loss is None:
        if continuous:
            raise ConfigError(
                f"env.actions: '{cfg.env.actions}' needs an actor-critic algorithm (algo=sac, td3 or ddpg); "
                f"algo '{cfg.algo.name}' takes discrete actions"
            )
        return
    if loss not in ACTOR_CRITIC_LOSSES:
        raise ConfigError(f"algo.actor_critic.loss: unknown '{loss}' (expected one of {list(ACTOR_CRITIC_LOSSES)})")
    commands = {"sac_discrete": ("discrete",), "ppo": ("discrete", "continuous", "twist")}.get(
        loss, ("continuous", "twist")
    )
    wrong = {
        "network.head": (cfg.network.head, "q"),
        "network.noisy": (cfg.network.noisy, False),
        "network.dropout": (cfg.network.dropout, 0.0),
        "replay_buffer.prioritized": (cfg.replay_buffer.prioritized, False),
        "algo.loss.distributional": (cfg.algo.loss.distributional, False),
        "algo.target_update.copy_on_episode_end": (cfg.algo.target_update.copy_on_episode_end, False),
    }
    if loss in ON_POLICY_LOSSES:  # no replay, no target network: each rollout is trained on once
        wrong |= {"algo.n_step": (cfg.algo.n_step, 1), "train.random_frames": (cfg.train.random_frames, 0)}
    else:
        wrong["algo.target_update.kind"] = (cfg.algo.target_update.kind, "soft")
    if loss not in STACKED_ACTOR_CRITICS:  # no stacked update of theirs yet
        wrong["train.learner"] = (cfg.train.learner, "torchrl")
    if cfg.env.actions not in commands:
        expected = " or ".join(commands)
        raise ConfigError(f"env.actions: {cfg.env.actions} with algo '{cfg.algo.name}' ({loss}); expected {expected}")
    for key, (value, expected) in wrong.items():
        if value != expected:
            raise ConfigError(f"{key}: {value} with algo '{cfg.algo.name}' ({loss}); expected {expected}")
    if loss in ON_POLICY_LOSSES:
        _check_rollout(cfg)


def _check_rollout(cfg: Any) -> None:
    """PPO's rollout (replay_buffer.capacity frames a member) fills in whole collector batches and splits into
    whole minibatches: it is trained on exactly when full, every row once an epoch."""
    rollout, minibatch = cfg.replay_buffer.capacity, cfg.replay_buffer.batch_size
    batch = cfg.train.frames_per_batch or cfg.train.num_envs
    if rollout % batch or rollout % minibatch:
        raise ConfigError(
            f"replay_buffer.capacity: PPO's rollout of {rollout} frames is not a multiple of the collector batch "
            f"({batch} frames) and of replay_buffer.batch_size ({minibatch}); expected a multiple of both"
        )


def check_logger(cfg: Any) -> None:
    """A known backend whose package is installed: one line at start, not an ImportError mid-run."""
    if cfg.backend not in LOGGER_BACKENDS:
        raise ConfigError(f"logger.backend: unknown '{cfg.backend}' (expected one of {list(LOGGER_BACKENDS)})")
    package = LOGGER_BACKENDS[cfg.backend]
    if package is not None and importlib.util.find_spec(package) is None:
        raise ConfigError(f"logger={cfg.backend}: the '{package}' package is not installed (pip install {package})")


def check_run_config(cfg: Any) -> None:
    """Every numeric key within its schema range, the few limits that join two keys and the logger's
    package: one line each."""

    check_ranges(cfg, RunConfig)
    if not DEVICE.fullmatch(str(cfg.device)):
        raise ConfigError(f"device: '{cfg.device}' is not supported (expected auto, cpu, cuda or cuda:N)")
    if cfg.train.episodes is None and cfg.train.frames is None:
        raise ConfigError("train: set train.episodes or train.frames (both are null)")
    check_actor_critic(cfg)
    frames_per_batch = cfg.train.frames_per_batch
    if frames_per_batch is not None and frames_per_batch % cfg.train.num_envs:
        raise ConfigError(
            f"train.frames_per_batch: {frames_per_batch} is not a multiple of train.num_envs {cfg.train.num_envs}; "
            "expected whole steps of every environment"
        )
    if cfg.replay_buffer.capacity < cfg.replay_buffer.batch_size:
        raise ConfigError(
            f"replay_buffer.capacity: {cfg.replay_buffer.capacity} is below replay_buffer.batch_size "
            f"{cfg.replay_buffer.batch_size}; expected at least one batch of rows"
        )
    if cfg.train.learner not in LEARNERS:
        raise ConfigError(f"train.learner: unknown '{cfg.train.learner}' (expected one of {list(LEARNERS)})")
    check_logger(cfg.logger)
    check_network(cfg.network)
    check_distributional(cfg.algo, cfg.network)
    if cfg.exploration.eps_end > cfg.exploration.eps_init:
        raise ConfigError(
            f"exploration.eps_end: {cfg.exploration.eps_end} is above exploration.eps_init {cfg.exploration.eps_init}"
        )
    check_curriculum(cfg.curriculum)


def check_curriculum(curriculum: Any) -> None:
    """One budget per stage (their range is the schema's); every stage's world loads."""
    from tb3rl.worlds import WorldError, load_world

    for name in ("episodes", "frames"):
        budgets = curriculum[name]
        if budgets is not None and len(budgets) != len(curriculum.worlds):
            raise ConfigError(
                f"curriculum.{name}: {len(budgets)} budgets for {len(curriculum.worlds)} worlds; expected one per world"
            )
    for k, world in enumerate(curriculum.worlds):
        try:
            load_world(world)
        except WorldError as error:
            raise WorldError(f"curriculum.worlds[{k}]: {error}") from None


def compose_config(overrides: list[str] | None = None, config_name: str = "config") -> Any:
    """The config ``launch/run.py`` would see with these overrides (for notebooks, tests, benchmarks)."""
    from hydra import compose, initialize_config_dir

    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name=config_name, overrides=list(overrides or []))


def register_configs() -> None:
    """Register the schemas; ``conf/config.yaml`` and ``conf/evaluate.yaml`` list them first."""
    store = ConfigStore.instance()
    store.store(name="run_schema", node=RunConfig)
    store.store(name="evaluate_schema", node=EvaluateConfig)
    store.store(name="export_schema", node=ExportConfig)
    from tb3rl.bridge.config import DriveConfig, ReplayConfig, SimRobotConfig

    store.store(name="drive_schema", node=DriveConfig)
    store.store(name="replay_schema", node=ReplayConfig)
    store.store(name="sim_robot_schema", node=SimRobotConfig)
