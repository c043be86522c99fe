# @package _global_
# SAC (Haarnoja et al. 2018, its learned temperature as in "SAC: Algorithms and Applications") on
# continuous angular commands (env.actions=continuous), with TorchRL's SACLoss and the settings of
# TorchRL's sota-implementations/sac/config.yaml: two critics, MSE, gamma 0.99, one Adam at 3e-4 for
# actor, critics and temperature, batch 256, Polyak 0.005, 256x256 ReLU MLPs, alpha from 1 towards the
# target entropy -1 (one command), 25,000 uniformly random frames first. Kept from the paper: the
# replay capacity and one update per transition. No epsilon-greedy: the policy samples. All members
# update together as stacked weights (tb3rl/population/stacked_actor_critic.py; train.learner=torchrl
# runs TorchRL's SACLoss for each member instead).
defaults:
  - /exploration/none@exploration
  - _self_

algo:
  name: sac
  actor_critic:
    loss: sac
  target_update:
    kind: soft
    tau: 0.005
    copy_on_episode_end: false
env:
  actions: continuous
network:
  hidden_sizes: [256, 256]
  dropout: 0.0
optim:
  lr: 3.0e-4
replay_buffer:
  batch_size: 256
train:
  random_frames: 25000
