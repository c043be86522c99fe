# @package _global_
# TD3 (Fujimoto et al. 2018) on continuous angular commands, with TorchRL's TD3Loss and the settings
# of TorchRL's sota-implementations/td3/config.yaml: everything SAC's file sets (conf/algo/sac.yaml)
# but the loss, plus target smoothing noise 0.2 clipped at 0.5 and Gaussian acting noise 0.1 (fractions
# of each command's half-range), the actor and targets moving every second update.
defaults:
  - sac
  - _self_

algo:
  name: td3
  actor_critic:
    loss: td3
    policy_delay: 2
optim:
  eps: 1.0e-4  # sota td3/config.yaml's adam_eps
