# @package _global_
# The actor-critic study: SAC, TD3, DDPG, PPO and discrete SAC beside DQN and DDQN under the paper's
# protocol (3 worlds x 5 seeds, the paper's budgets, each algorithm's YAML otherwise, the test protocol
# every 500 episodes). Each algorithm's seeds of a world train as one population (DQN and DDQN together).
#   python launch/run.py +experiment=actor_critic hydra.sweep.dir=D               # all 105 jobs
#   python launch/run.py +experiment=actor_critic world=first algo=ddqn,ppo hydra.sweep.dir=D   # a subset
#   python launch/report.py D --out docs/results/actor_critic
defaults:
  - paper
  - _self_

hydra:
  sweep:
    dir: outputs/sweeps/actor_critic/${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      algo: dqn,ddqn,sac,td3,ddpg,ppo,sac_discrete
