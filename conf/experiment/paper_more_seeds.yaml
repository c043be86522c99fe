# @package _global_
# The paper-text thresholds (0.25 / 0.12 m) extended from the published 5 seeds to 10: seeds 6-10 of
# the paper's protocol. Point hydra.sweep.dir at the 5-seed sweep's folder to keep all 10 in one place
# (job folders are named by their overrides, so the published jobs are skipped with resume=true).
#   python launch/run.py +experiment=paper_more_seeds hydra.sweep.dir=outputs/sweeps/paper_population/main resume=true
defaults:
  - paper
  - _self_

hydra:
  sweep:
    dir: outputs/sweeps/paper_more_seeds/${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      seed: 6,7,8,9,10
