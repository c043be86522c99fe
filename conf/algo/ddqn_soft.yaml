# A variant that exists only as YAML: Double DQN with Polyak-averaged targets (torchrl SoftUpdate).
defaults:
  - ddqn
  - _self_
name: ddqn_soft
target_update:
  kind: soft  # at the schema's tau, 0.005
  copy_on_episode_end: false
