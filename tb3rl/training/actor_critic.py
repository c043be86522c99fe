"""TorchRL's actor-critic pieces: SAC, TD3, DDPG and PPO on continuous commands, discrete SAC on the paper's
actions (``algo.actor_critic.loss``).

Each member gets what TorchRL's sota-implementations build: an MLP actor and MLP critics over
``network.hidden_sizes``, the loss module, a soft target updater and Adam. The actor's command is
squashed into the angular range by tanh; the test protocol's greedy command is the deterministic one
(TD3 and DDPG's actor; SAC's and PPO's tanh of their Gaussian's mean), and discrete SAC's the most probable action,
the same module ``launch/evaluate.py`` loads.
"""

from __future__ import annotations

import torch
from tensordict.nn import AddStateIndependentNormalScale, InteractionType, TensorDictModule, TensorDictSequential
from tensordict.nn.distributions import NormalParamExtractor
from torch import nn
from torch.distributions import Categorical
from torchrl.data import Categorical as CategoricalSpec
from torchrl.data import TensorSpec
from torchrl.envs import EnvBase
from torchrl.modules import MLP, AdditiveGaussianModule, ProbabilisticActor, QValueActor, TanhNormal, ValueOperator
from torchrl.objectives import ClipPPOLoss, DDPGLoss, DiscreteSACLoss, SACLoss, SoftUpdate, TD3Loss, ValueEstimators

from tb3rl.config import AlgoConfig, NetworkConfig, OptimConfig
from tb3rl.training import factories


class SquashedCommand(nn.Module):
    """The first ``width`` outputs (SAC's means; the whole output of TD3 and DDPG's actor) as commands in
    [low, high]: ``tanh``, scaled and shifted, as TorchRL's TanhNormal maps its samples."""

    def __init__(self, width: int, low: torch.Tensor, high: torch.Tensor) -> None:
        super().__init__()
        self.width = width
        self.register_buffer("spread", (high - low) / 2)
        self.register_buffer("middle", (high + low) / 2)

    def forward(self, outputs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(outputs[..., : self.width]) * self.spread + self.middle


def actor_outputs(algo: AlgoConfig, env: EnvBase) -> int:
    """The actor network's outputs: a mean and a scale per command for SAC, the commands for TD3 and DDPG,
    a mean per command for PPO (its scale is a parameter of its own), a logit per action for discrete SAC."""
    spec = env.action_spec_unbatched
    if discrete(env):
        return spec.n
    return 2 * spec.shape[-1] if algo.actor_critic.loss == "sac" else spec.shape[-1]


def discrete(env: EnvBase) -> bool:
    """The paper's action indices (discrete SAC, PPO on env.actions=discrete) rather than commands."""
    return isinstance(env.action_spec_unbatched, CategoricalSpec)


def _mlp(network: NetworkConfig, inputs: int, outputs: int, device: torch.device) -> MLP:
    activation = factories.activation_class(network.activation)
    return MLP(inputs, outputs, num_cells=list(network.hidden_sizes), activation_class=activation, device=device)


def make_greedy_actor(
    algo: AlgoConfig, network: NetworkConfig, env: EnvBase, device: torch.device
) -> TensorDictModule | QValueActor:
    """The deterministic actor (observation -> action): what acting builds on and evaluate loads; over
    discrete actions it takes the largest logit, as a Q-network's greedy action (so it exports as one)."""
    spec = env.action_spec_unbatched.to(device)
    inputs = env.observation_spec["observation"].shape[-1]
    body = _mlp(network, inputs, actor_outputs(algo, env), device)
    if discrete(env):
        return QValueActor(body, in_keys=["observation"], spec=spec)
    squash = SquashedCommand(spec.shape[-1], spec.space.low, spec.space.high).to(device)
    return TensorDictModule(nn.Sequential(body, squash), in_keys=["observation"], out_keys=["action"])


def make_parts(
    algo: AlgoConfig, network: NetworkConfig, optim: OptimConfig, env: EnvBase, device: torch.device
) -> factories.LossParts:
    """A member's actor, critic, loss, target updater and Adam; its weights from torch's global stream, as a
    single run draws them (the caller seeds it)."""
    if algo.actor_critic.loss == "ppo":
        return _ppo_parts(algo, network, optim, env, device)
    greedy = make_greedy_actor(algo, network, env, device)
    if algo.actor_critic.loss == "sac_discrete":
        return _discrete_sac_parts(algo, network, optim, env, greedy)
    spec = env.action_spec_unbatched.to(device)
    inputs = env.observation_spec["observation"].shape[-1] + spec.shape[-1]
    critic = ValueOperator(_mlp(network, inputs, 1, device), in_keys=["action", "observation"])
    ac, half_range = algo.actor_critic, (spec.space.high - spec.space.low) / 2  # noise scales, one a command
    if ac.loss == "sac":
        body = greedy.module[0]
        parameters = TensorDictModule(
            nn.Sequential(body, NormalParamExtractor()), in_keys=["observation"], out_keys=["loc", "scale"]
        )
        bounds = {"low": spec.space.low, "high": spec.space.high, "tanh_loc": False}
        acting = ProbabilisticActor(
            parameters,
            in_keys=["loc", "scale"],
            spec=spec,
            distribution_class=TanhNormal,
            distribution_kwargs=bounds,
            default_interaction_type=InteractionType.RANDOM,
        )
        loss = SACLoss(
            acting,
            critic,
            num_qvalue_nets=ac.num_qvalue_nets,
            loss_function=algo.loss.loss_function,
            alpha_init=ac.alpha_init,
            action_spec=spec,
        )
    else:
        std = (ac.exploration_noise * half_range).tolist()
        noise = AdditiveGaussianModule(spec, sigma_init=1.0, sigma_end=1.0, std=std)
        acting = TensorDictSequential(greedy, noise)
        if ac.loss == "td3":
            loss = TD3Loss(
                greedy,
                critic,
                action_spec=spec,
                num_qvalue_nets=ac.num_qvalue_nets,
                policy_noise=ac.policy_noise * half_range,
                noise_clip=ac.noise_clip * half_range,
                loss_function=algo.loss.loss_function,
            )
        else:
            loss = DDPGLoss(greedy, critic, loss_function=algo.loss.loss_function, delay_actor=True)
    loss.make_value_estimator(gamma=algo.gamma)
    updater = SoftUpdate(loss, tau=algo.target_update.tau)
    actor_every = ac.policy_delay if ac.loss == "td3" else 1
    optimizer = factories.make_optimizer(optim, loss.parameters())
    return factories.LossParts(acting, greedy, loss, updater, optimizer, actor_every)


def _discrete_sac_parts(
    algo: AlgoConfig, network: NetworkConfig, optim: OptimConfig, env: EnvBase, greedy: QValueActor
) -> factories.LossParts:
    """Discrete SAC (Christodoulou 2019): a categorical policy over the greedy actor's logits, Q-critics of
    every action."""
    spec, ac = env.action_spec_unbatched.to(greedy.spec.device), algo.actor_critic
    acting = _categorical_policy(greedy, spec)
    inputs = env.observation_spec["observation"].shape[-1]
    critic = TensorDictModule(
        _mlp(network, inputs, spec.n, spec.device), in_keys=["observation"], out_keys=["action_value"]
    )
    loss = DiscreteSACLoss(
        acting,
        critic,
        action_space=spec,
        num_actions=spec.n,
        num_qvalue_nets=ac.num_qvalue_nets,
        loss_function=algo.loss.loss_function,
        alpha_init=ac.alpha_init,
        target_entropy_weight=ac.target_entropy_weight,
    )
    loss.make_value_estimator(gamma=algo.gamma)
    updater = SoftUpdate(loss, tau=algo.target_update.tau)
    return factories.LossParts(acting, greedy, loss, updater, factories.make_optimizer(optim, loss.parameters()))


def _ppo_parts(
    algo: AlgoConfig, network: NetworkConfig, optim: OptimConfig, env: EnvBase, device: torch.device
) -> factories.LossParts:
    """PPO as TorchRL's sota ppo_mujoco builds it: a TanhNormal policy whose means are the greedy actor's
    and whose scale is one state-independent parameter a command, a state-value critic, orthogonal weights
    (gain 1 for the actor, 0.01 for the critic) and zero biases; ClipPPOLoss with GAE. No target network.
    On discrete actions the policy is categorical over the greedy actor's logits (as sota ppo_atari's)."""
    greedy = make_greedy_actor(algo, network, env, device)
    spec, ac = env.action_spec_unbatched.to(device), algo.actor_critic
    if discrete(env):
        _orthogonal(greedy.module[0].module, 1.0)
        acting = _categorical_policy(greedy, spec)
    else:
        body = greedy.module[0]
        _orthogonal(body, 1.0)
        scale = AddStateIndependentNormalScale(spec.shape[-1], scale_lb=1e-8, device=device)
        parameters = TensorDictModule(nn.Sequential(body, scale), in_keys=["observation"], out_keys=["loc", "scale"])
        acting = ProbabilisticActor(
            parameters,
            in_keys=["loc", "scale"],
            spec=spec,
            distribution_class=TanhNormal,
            distribution_kwargs={"low": spec.space.low, "high": spec.space.high, "tanh_loc": False},
            default_interaction_type=InteractionType.RANDOM,
        )
    value = _mlp(network, env.observation_spec["observation"].shape[-1], 1, device)
    _orthogonal(value, 0.01)
    loss = ClipPPOLoss(
        acting,
        ValueOperator(value, in_keys=["observation"]),
        clip_epsilon=ac.clip_epsilon,
        entropy_bonus=ac.entropy_coef > 0,
        entropy_coeff=ac.entropy_coef,
        critic_coeff=ac.critic_coef,
        loss_critic_type=algo.loss.loss_function,
        normalize_advantage=True,
    )
    loss.make_value_estimator(ValueEstimators.GAE, gamma=algo.gamma, lmbda=ac.gae_lambda, average_gae=False)
    return factories.LossParts(acting, greedy, loss, None, factories.make_optimizer(optim, loss.parameters()))


def _categorical_policy(greedy: QValueActor, spec: TensorSpec) -> ProbabilisticActor:
    """A policy sampling the discrete actions from the softmax of the greedy actor's logits (its network)."""
    logits = TensorDictModule(greedy.module[0].module, in_keys=["observation"], out_keys=["logits"])
    return ProbabilisticActor(
        logits,
        in_keys=["logits"],
        spec=spec,
        distribution_class=Categorical,
        default_interaction_type=InteractionType.RANDOM,
    )


def _orthogonal(mlp: nn.Module, gain: float) -> None:
    """Orthogonal weights and zero biases for every linear layer, drawn from torch's global stream."""
    for layer in mlp.modules():
        if isinstance(layer, nn.Linear):
            nn.init.orthogonal_(layer.weight, gain)
            nn.init.zeros_(layer.bias)
