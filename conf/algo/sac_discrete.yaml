# @package _global_
# Discrete SAC (Christodoulou 2019) over the paper's five actions, with TorchRL's DiscreteSACLoss and
# the settings of TorchRL's sota-implementations/sac/config_discrete.yaml: a categorical policy and two
# Q-critics of every action (256x256 ReLU MLPs), MSE, gamma 0.99, one Adam at 3e-4, batch 256, Polyak
# 0.005, the target entropy 0.2 of the uniform policy's (that file lowers TorchRL's 0.98 for small action
# sets), 1,000 uniformly random frames first. Kept from the paper: the replay capacity and one update
# per transition. No epsilon-greedy: the policy samples; the test protocol's greedy action is its most
# probable one. All members update together as stacked weights (tb3rl/population/stacked_actor_critic.py;
# train.learner=torchrl runs TorchRL's DiscreteSACLoss for each member instead).
defaults:
  - /exploration/none@exploration
  - _self_

algo:
  name: sac_discrete
  actor_critic:
    loss: sac_discrete
    target_entropy_weight: 0.2
  target_update:
    kind: soft
    tau: 0.005
    copy_on_episode_end: false
network:
  hidden_sizes: [256, 256]
  dropout: 0.0
optim:
  lr: 3.0e-4
replay_buffer:
  batch_size: 256
train:
  random_frames: 1000
