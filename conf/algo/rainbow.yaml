# @package _global_
# Rainbow (Hessel et al. 2018) as far as TorchRL's pieces combine: C51's distributional loss,
# noisy layers (no epsilon-greedy), 3-step returns and prioritised replay, double by construction
# (TorchRL's DistributionalDQNLoss picks the next action online and scores it with the target). Not
# dueling: the distributional network has the plain head (network.head=dueling and
# algo.loss.double_dqn=true are refused with one line). Trains as a population. The same as
# `algo=c51 algo.n_step=3 network=noisy replay_buffer=prioritized`.
defaults:
  - /algo/c51@algo
  - /network/noisy
  - /replay_buffer/prioritized@replay_buffer
  - _self_

algo:
  name: rainbow
  n_step: 3
