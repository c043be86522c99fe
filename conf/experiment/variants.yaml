# @package _global_
# The value-based family's study: every named variant beside DQN and DDQN under the paper's protocol
# (3 worlds x 5 seeds, the paper's budgets, the authors' hyperparameters otherwise, the test protocol
# every 500 episodes). The population trainer takes each variant's seeds of a world together (DQN and
# DDQN in one population), every variant included.
#   python launch/run.py +experiment=variants hydra.sweep.dir=D                # all 105 jobs
#   python launch/run.py +experiment=variants world=first hydra.sweep.dir=D    # one world, same folders
#   python launch/report.py D --out docs/results/variants                      # variants.md beside Table 1
defaults:
  - paper
  - _self_

hydra:
  sweep:
    dir: outputs/sweeps/variants/${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      algo: dqn,ddqn,ddqn_soft,ddqn_huber,ddqn_dueling_per,c51,rainbow
