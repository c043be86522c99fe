"""Structured config schemas: Hydra rejects unknown keys and wrong types at compose time.

Defaults are the authors' hyperparameters (paper-facts section 2) unless a comment says otherwise.
Call :func:`register_configs` once before composing (the launchers and tests do).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from tb3rl.envs.config import EnvConfig

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"
"""The Hydra config tree; the package is installed in editable mode, so it sits beside it."""


@dataclass
class NetworkConfig:
    """An MLP Q-network; input and output sizes come from the environment's specs."""

    hidden_sizes: list[int] = field(default_factory=lambda: [256, 256])
    activation: str = "relu"  # a torch.nn class name, case-insensitive: relu, tanh, elu, ...
    dropout: float = 0.2  # before the output layer, as in the authors' code; 0 for none


@dataclass
class LossConfig:
    """Arguments of torchrl.objectives.DQNLoss."""

    loss_function: str = "l2"  # authors: MSE; "smooth_l1" is the Huber loss
    double_dqn: bool = False  # DDQN: the online net picks argmax a', the target net evaluates it
    delay_value: bool = True  # keep a target network


@dataclass
class TargetUpdateConfig:
    """How the target network follows the online one (torchrl HardUpdate or SoftUpdate)."""

    kind: str = "hard"  # "hard" copies every `period` gradient steps; "soft" is Polyak averaging
    period: int = 2000  # authors: hard copy every 2000 steps
    tau: float = 0.005  # soft-update rate (only for kind=soft)
    copy_on_episode_end: bool = True  # authors' code also copies at every episode end


@dataclass
class AlgoConfig:
    name: str = MISSING
    gamma: float = 0.99
    loss: LossConfig = field(default_factory=LossConfig)
    target_update: TargetUpdateConfig = field(default_factory=TargetUpdateConfig)


@dataclass
class ExplorationConfig:
    """Epsilon-greedy exploration during training."""

    schedule: str = "multiplicative"  # authors: eps *= decay at every learning step; or "linear"
    eps_init: float = 1.0
    eps_end: float = 0.05
    decay: float = 0.99  # multiplicative schedule
    annealing_steps: int = 10_000  # linear schedule: learning steps from eps_init to eps_end


@dataclass
class ReplayBufferConfig:
    capacity: int = 1_000_000
    batch_size: int = 64
    prioritized: bool = False
    alpha: float = 0.6  # prioritized replay only
    beta: float = 0.4


@dataclass
class OptimConfig:
    lr: float = 2.5e-4  # Adam, authors' learning rate
    fused: bool = True  # torch's fused Adam kernel (CPU and CUDA): measured ~0.1 ms vs ~1 ms per step here
    max_grad_norm: float | None = None  # the authors do not clip


@dataclass
class TrainConfig:
    """Training budget and loop settings; the budget is episodes or frames, whichever ends first."""

    episodes: int | None = 300  # quick-start budget (~4 min on 2 cores); the paper: 3000 first, 5000 others
    frames: int | None = None  # environment steps over all environments
    budget_scale: float = 1.0  # multiplies both budgets (0.1: a tenth of the paper's episodes)
    num_envs: int = 1  # environments stepped together; each env step is one transition
    frames_per_batch: int | None = None  # per collector batch; default one step of every env
    learning_starts: int = 64  # transitions in the buffer before the first update (authors)
    updates_per_frame: float = 1.0  # gradient steps per collected transition (authors: 1)
    checkpoint_every_episodes: int = 100
    eval_every_episodes: int | None = None  # also run the test protocol every K episodes
    stop_at_success_rate: float | None = None  # end training once a periodic eval reaches this SR (0-1)
    log_every_frames: int = 1000
    progress: bool = True  # tqdm progress bar
    compile: bool = False  # torch.compile the loss (about 2x faster updates after ~10 s of compiling)
    torch_threads: int | None = 1  # intra-op threads; 1 is fastest for batch-64 updates on a 2-core machine


@dataclass
class EvalConfig:
    """The paper's test protocol: trials_per_goal trials of each of the world's test goals."""

    trials_per_goal: int = 25
    epsilon: float = 0.1  # authors test with 10 % random actions; 0 is greedy
    save_trajectories: bool = True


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
    seed: int = 0
    device: str = "auto"  # auto | cpu | cuda | cuda:N
    resume: bool = False  # continue from <run dir>/checkpoint.pt
    run_dir: str | None = None  # where artefacts go; None uses Hydra's output directory


@dataclass
class EvaluateConfig:
    """``launch/evaluate.py``: the test protocol on a saved agent, without training."""

    checkpoint: str = MISSING  # path to a run's checkpoint.pt
    world: Any = None  # from the world group (world=third); None: the world it was trained in
    eval: EvalConfig = field(default_factory=EvalConfig)
    seed: int = 0
    device: str = "auto"
    out_dir: str | None = None  # None uses Hydra's output directory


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
