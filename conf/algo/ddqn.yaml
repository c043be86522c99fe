# Double DQN (van Hasselt et al. 2016): DQN with the online net choosing the next action.
defaults:
  - dqn
  - _self_
name: ddqn
loss:
  double_dqn: true
