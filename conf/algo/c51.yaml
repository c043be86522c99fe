# C51 (Bellemare et al. 2017): a distribution of returns over algo.support's fixed atoms (51 between
# -20 and 200, this task's collision and goal rewards), TorchRL's DistributionalQValueActor and
# DistributionalDQNLoss; otherwise the authors' DQN settings (target copies, gamma). TorchRL's loss
# is double by construction (the online network picks the next action, the target scores it), so
# loss.double_dqn stays false.
defaults:
  - dqn
  - _self_
name: c51
loss:
  distributional: true
