# DQN (Mnih et al. 2015) with the authors' settings: MSE loss, gamma 0.99, hard target copy
# every 2000 gradient steps and at every episode end.
name: dqn
gamma: 0.99
loss:
  loss_function: l2
  double_dqn: false
  delay_value: true
target_update:
  kind: hard
  period: 2000
  copy_on_episode_end: true
