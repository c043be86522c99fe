# @package _global_
# DDPG (Lillicrap et al. 2016) on continuous angular commands, with TorchRL's DDPGLoss (one critic,
# target actor and critic) and the settings of TorchRL's sota-implementations/ddpg/config.yaml as
# SAC's file sets them (conf/algo/sac.yaml). Acting noise is Gaussian, 0.1 of each command's half-range, as in
# Fujimoto et al.'s DDPG: Ornstein-Uhlenbeck noise would carry a state per robot into every checkpoint.
defaults:
  - sac
  - _self_

algo:
  name: ddpg
  actor_critic:
    loss: ddpg
optim:
  weight_decay: 1.0e-4  # sota ddpg/config.yaml's, on actor and critic
