# @package _global_
# PPO (Schulman et al. 2017) on continuous angular commands, with TorchRL's ClipPPOLoss and GAE and the
# settings of TorchRL's sota-implementations/ppo/config_mujoco.yaml: rollouts of 2048 frames a member
# (replay_buffer.capacity: the on-policy buffer, emptied after each rollout's training), 10 epochs of
# minibatches of 64, gamma 0.99, GAE lambda 0.95, ratio clip 0.2, critic weight 0.25, no entropy bonus,
# L2 critic loss, advantages normalised per minibatch, Adam at 3e-4 with eps 1e-5, 64x64 tanh MLPs with
# orthogonal weights and a state-independent scale (tb3rl/training/actor_critic.py). Not carried over:
# sota's linear learning-rate anneal (a budget in episodes does not say how many updates are to come) and
# its VecNorm (this observation is bounded). The policy samples; no epsilon-greedy. Each member trains
# through TorchRL's loss module (train.learner=torchrl): there is no stacked PPO update yet.
defaults:
  - /exploration/none@exploration
  - _self_

algo:
  name: ppo
  actor_critic:
    loss: ppo
  target_update:
    copy_on_episode_end: false
env:
  actions: continuous
network:
  hidden_sizes: [64, 64]
  activation: tanh
  dropout: 0.0
optim:
  lr: 3.0e-4
  eps: 1.0e-5
replay_buffer:
  capacity: 2048
train:
  learner: torchrl
