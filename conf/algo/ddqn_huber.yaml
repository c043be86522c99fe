# A variant that exists only as YAML: Double DQN with the Huber (smooth L1) TD loss.
defaults:
  - ddqn
  - _self_
name: ddqn_huber
loss:
  loss_function: smooth_l1
