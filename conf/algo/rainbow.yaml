# @package _global_
# Rainbow (Hessel et al. 2018) as far as TorchRL's pieces combine: C51's distributional loss,
# noisy layers (no epsilon-greedy), 3-step returns and prioritised replay. Not double and not
# dueling: TorchRL's DistributionalDQNLoss has no double-DQN target, and the distributional network
# has the plain head (both refused with one line if asked for). The same as
# `algo=c51 algo.n_step=3 network=noisy replay_buffer=prioritized`.
defaults:
  - /algo/c51@algo
  - /network/noisy
  - /replay_buffer/prioritized@replay_buffer
  - _self_

algo:
  name: rainbow
  n_step: 3
