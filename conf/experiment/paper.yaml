# @package _global_
# The paper's full protocol: 2 algorithms x 3 worlds x 5 seeds, 3000 / 5000 / 5000 training episodes
# (each world file carries its paper budget), the authors' hyperparameters, the paper's test protocol.
#   python launch/run.py +experiment=paper                       # all 30 jobs, 3 populations of 10, two at a time
#   python launch/run.py +experiment=paper hydra.sweep.dir=D resume=true   # finish an interrupted sweep
#   python launch/run.py +experiment=paper world=first seed=1,2 hydra.sweep.dir=D   # a subset, same folders
defaults:
  - override /algo: dqn
  - _self_

train:
  episodes: ${world.paper_episodes}
  progress: false
  eval_every_episodes: 500  # the test protocol along the way (own RNG stream: training is unchanged)

hydra:
  mode: MULTIRUN
  sweep:
    dir: outputs/sweeps/paper/${now:%Y-%m-%d_%H-%M-%S}
    # a job's folder is named by its overrides alone (no job number), so a subset sweep and the
    # full sweep share folders and `resume=true` skips what either finished
    subdir: ${hydra.job.override_dirname}
  sweeper:
    params:
      # seed-major order: an interrupted sweep holds complete seeds of every world and algorithm
      seed: 1,2,3,4,5
      world: first,second,third
      algo: dqn,ddqn
