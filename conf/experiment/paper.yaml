# @package _global_
# The paper's full protocol: 2 algorithms x 3 worlds x 5 seeds, 3000 / 5000 / 5000 training episodes
# (each world file carries its paper budget), the authors' hyperparameters, the paper's test protocol.
#   python launch/run.py +experiment=paper                       # all 30 jobs, one after another
#   python launch/run.py +experiment=paper hydra.sweep.dir=D resume=true   # finish an interrupted sweep
defaults:
  - override /algo: dqn
  - _self_

train:
  episodes: ${world.paper_episodes}
  progress: false
  compile: true  # speed only: the same algorithm, about 2x faster updates

hydra:
  mode: MULTIRUN
  sweep:
    dir: outputs/sweeps/paper/${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      world: first,second,third
      algo: dqn,ddqn
      seed: 1,2,3,4,5
