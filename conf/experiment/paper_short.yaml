# @package _global_
# The paper's protocol at a tenth of its training budget (300 / 500 / 500 episodes) and 3 seeds:
# what fits in about an hour on a 2-core laptop. Same algorithms, worlds and test protocol.
#   python launch/run.py +experiment=paper_short hydra/launcher=joblib hydra.launcher.n_jobs=2
defaults:
  - paper
  - _self_

train:
  budget_scale: 0.1

hydra:
  sweep:
    dir: outputs/sweeps/paper_short/${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      seed: 1,2,3
